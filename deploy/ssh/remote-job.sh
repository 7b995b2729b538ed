# The front-end half of sparsecast-remote. The launcher pipes this file to
# `bash -s -- COMMAND ARGS` over its ssh connection, so the front end needs
# no copy of it and always runs the launcher's own version.
#
#   prepare SLURM                 make a private job directory, print its path
#                                 (the launcher may put scene.toml there, and
#                                 `dataset`: the path of a grid file to render)
#   start DIR RANKS BIN HOSTFILE SECONDS [MPIRUN ARGS...]
#                                 start the MPI job in its own session
#   submit DIR RANKS BIN TEMPLATE SECONDS ADDRESS
#                                 the same through Slurm (sbatch); the relay
#                                 listens on ADDRESS (empty: the node's first)
#   version BIN                   the front end's `relay --version`
#   status DIR                    `ready ENDPOINT`, `waiting`, or `failed` + log
#   token DIR                     the relay's token (read over ssh only)
#   stop DIR                      end the job, wait for it, remove DIR
#
# A job outlives the ssh connection that started it (setsid, no terminal), so a
# dropped tunnel loses nothing; `timeout` bounds it in case the launcher is
# killed without a chance to stop it.
#
# Every value is used exactly as given: quoted, never pasted into a script or
# a sed expression; relative paths are made absolute first (from the home
# folder, where ssh starts) and options take theirs as `--name=VALUE`, so
# that no value is read as code or as an option.
set -euo pipefail

fail() { echo "$(hostname): $*" >&2; exit 1; }

# OpenMPI refuses root and more ranks than cores unless told.
mpi_environment() {
    if [ "$(id -u)" -eq 0 ]; then
        export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
    fi
    export OMPI_MCA_rmaps_base_oversubscribe=1
}

# absolute VAR PATH: sets VAR to PATH from / (an empty PATH stays empty).
absolute() { case $2 in "" | /*) printf -v "$1" %s "$2" ;; *) printf -v "$1" %s "$PWD/$2" ;; esac; }

# whole NAME VALUE: VALUE is a positive integer (before any arithmetic on it).
whole() { [[ "$2" =~ ^[1-9][0-9]{0,8}$ ]] || fail "$1 must be a positive integer, got '$2'"; }

# binaries BIN: sets RELAY and RENDER_NODE, from BIN or else from PATH.
binaries() {
    local bin
    absolute bin "$1"
    if [ -n "$bin" ]; then
        RELAY="$bin/relay" RENDER_NODE="$bin/render-node"
    else
        RELAY="$(command -v relay || true)" RENDER_NODE="$(command -v render-node || true)"
    fi
    [ -n "$RELAY" ] && [ -x "$RELAY" ] ||
        fail "no relay binary (looked in ${1:-PATH}): build sparsecast there, or pass --bin-dir"
    [ -n "$RENDER_NODE" ] && [ -x "$RENDER_NODE" ] ||
        fail "no render-node binary (looked in ${1:-PATH}): build sparsecast there, or pass --bin-dir"
}

# fresh_run: a start of the job in $dir after an earlier one ended: that
# run's files go (its log kept as job.log.previous), so that a stale
# endpoint is never taken for the new relay's.
fresh_run() {
    rm -f -- "$dir/endpoint" "$dir/token" "$dir/relay.pid" "$dir/relay.sock" "$dir/slurm.job" "$dir/job.pid"
    if [ -f "$dir/job.log" ]; then mv -f -- "$dir/job.log" "$dir/job.log.previous"; fi
}

job_alive() {
    local dir=$1
    if [ -f "$dir/slurm.job" ]; then
        [ -n "$(squeue -h -j "$(cat "$dir/slurm.job")" 2>/dev/null)" ]
    else
        # mpirun gives each rank a process group of its own, but they all
        # stay in the session setsid made.
        [ -f "$dir/job.pid" ] && pgrep -s "$(cat "$dir/job.pid")" >/dev/null
    fi
}

# scene_options: sets `scene` to the relay's --scene= and --dataset= options
# for the files the launcher put in $dir.
scene_options() {
    fresh_run
    scene=()
    [ -f "$dir/scene.toml" ] && scene=(--scene="$dir/scene.toml")
    [ -f "$dir/dataset" ] && scene+=(--dataset="$(cat "$dir/dataset")")
    return 0
}

command=${1:?command}
shift
case "$command" in
prepare)
    # Slurm jobs run on compute nodes: their directory must be on a shared
    # file system (home); an mpirun job's stays on the front end.
    if [ "$1" = 1 ]; then
        mkdir -p -- "$HOME/.sparsecast/jobs"
        base="$HOME/.sparsecast/jobs"
    else
        base="${XDG_RUNTIME_DIR:-${TMPDIR:-/tmp}}"
    fi
    absolute base "$base"
    mktemp -d -- "$base/sparsecast-job.XXXXXX"
    ;;
start)
    dir=$1 ranks=$2 bin=$3 hostfile=$4 seconds=$5
    shift 5
    whole RANKS "$ranks"
    whole SECONDS "$seconds"
    command -v mpirun >/dev/null || fail "mpirun not found: install OpenMPI (openmpi-bin) or load its module"
    binaries "$bin"
    mpi_environment
    scene_options
    # The relay, rank 0, must stay here on the front end, where the tunnel
    # ends. OpenMPI fills hosts in hostfile order, one slot at a time, so a
    # hostfile that starts with this host and one slot puts rank 0 here and
    # the render ranks on the hosts of the user's hostfile.
    hosts=()
    if [ -n "$hostfile" ]; then
        [ -f "$hostfile" ] || fail "no hostfile $hostfile"
        { echo "$(hostname) slots=1"; grep -v "^[[:space:]]*#" <"$hostfile"; } >"$dir/hostfile"
        hosts=(--hostfile "$dir/hostfile")
    fi
    setsid timeout -k 10 "$seconds" mpirun "${hosts[@]}" "$@" \
        -n 1 "$RELAY" --state-dir="$dir" --listen-unix="$dir/relay.sock" "${scene[@]}" \
        : -n "$ranks" "$RENDER_NODE" \
        </dev/null >"$dir/job.log" 2>&1 &
    # setsid in a non-interactive shell execs: this pid leads the job's session.
    echo $! >"$dir/job.pid"
    ;;
submit)
    dir=$1 ranks=$2 bin=$3 template=$4 seconds=$5 address=$6
    whole RANKS "$ranks"
    whole SECONDS "$seconds"
    command -v sbatch >/dev/null || fail "sbatch not found: is this a Slurm front end?"
    binaries "$bin"
    absolute template "$template"
    [ -f "$template" ] || fail "no Slurm template $template"
    # Templates of before filled in @NAME@ fields; nothing fills them now.
    ! grep -q '@[A-Z_]*@' <"$template" ||
        fail "the Slurm template $template has @NAME@ fields, which are no longer filled in: start again from deploy/ssh/slurm.sbatch (it takes its values as arguments)"
    mpi_environment # sbatch passes the environment on to the job
    scene_options
    # The sizes as sbatch options (they override the template's #SBATCH
    # lines), the values as the batch script's arguments: sbatch hands them
    # over unchanged, as it does the script.
    sbatch --parsable --ntasks=$((ranks + 1)) --time=$(((seconds + 59) / 60)) \
        --output="$dir/job.log" -- "$template" "$dir" "$RELAY" "$RENDER_NODE" "$address" "${scene[@]}" |
        cut -d';' -f1 >"$dir/slurm.job"
    ;;
version)
    binaries "${1:-}"
    timeout 10 "$RELAY" --version
    ;;
status)
    dir=$1
    # A job that died leaves its endpoint behind: alive comes first.
    if ! job_alive "$dir"; then
        echo failed
        tail -n 30 "$dir/job.log" 2>/dev/null || true
    elif [ -s "$dir/endpoint" ]; then
        echo "ready $(cat "$dir/endpoint")"
    else
        echo waiting
    fi
    ;;
token)
    cat "$1/token"
    ;;
stop)
    dir=$1
    [ -d "$dir" ] || exit 0
    if [ -f "$dir/slurm.job" ]; then
        scancel "$(cat "$dir/slurm.job")" 2>/dev/null || true
        # scancel only asks; the job is gone once squeue stops listing it.
        for _ in $(seq 100); do job_alive "$dir" || break; sleep 0.1; done
    else
        # The relay ends the job cleanly on SIGTERM (every rank finalizes);
        # whatever is left after 5 s is killed with its whole session.
        if [ -f "$dir/relay.pid" ] && kill -TERM "$(cat "$dir/relay.pid")" 2>/dev/null; then
            for _ in $(seq 50); do job_alive "$dir" || break; sleep 0.1; done
        fi
        if job_alive "$dir"; then
            pkill -TERM -s "$(cat "$dir/job.pid")" || true
            for _ in $(seq 20); do job_alive "$dir" || break; sleep 0.1; done
            pkill -KILL -s "$(cat "$dir/job.pid")" || true
        fi
    fi
    rm -rf "$dir"
    ;;
*)
    fail "unknown command $command"
    ;;
esac
