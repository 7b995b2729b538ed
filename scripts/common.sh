# Shared by demo.sh and test.sh: system packages, MPI environment, build.
# Source it; it changes nothing until its functions are called.

SPARSECAST_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"

# Packages, and why:
#   libopenmpi-dev openmpi-bin  OpenMPI: mpi.h and libmpi to build rsmpi, mpirun to run the job
#   libclang-dev                bindgen (used by rsmpi's mpi-sys) parses mpi.h with libclang
MPI_PACKAGES="libopenmpi-dev openmpi-bin libclang-dev"
#   libx11-6 ... libfontconfig1  what the viewer window loads at run time (X11, keyboard, fonts)
#   libgl1-mesa-dri libegl1 libegl-mesa0  OpenGL in software (llvmpipe): no GPU needed
GUI_PACKAGES="libx11-6 libx11-xcb1 libxcursor1 libxi6 libxkbcommon-x11-0 libfontconfig1 libgl1-mesa-dri libegl1 libegl-mesa0"
#   xvfb xauth                  a virtual X display for the window tests
#   xdotool                     drags the mouse in that display, as a user would
#   openssh-server openssh-client  a real sshd on loopback for deploy/ssh's launcher tests
#   iproute2                    network namespaces as extra hosts for the multi-host test
#   slurmctld slurmd slurm-client munge  a real one-node Slurm for the launcher's --slurm test
TEST_PACKAGES="xvfb xauth xdotool openssh-server openssh-client iproute2 slurmctld slurmd slurm-client munge"

# ensure_packages PKG...: installs those not yet installed, saying which and why.
ensure_packages() {
    local missing=()
    for package in "$@"; do
        dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
    done
    [ ${#missing[@]} -eq 0 ] && return 0
    echo "sparsecast: installing missing system packages: ${missing[*]}"
    echo "sparsecast: (OpenMPI and libclang to build and run the MPI job; X11/Mesa/Xvfb libraries for the viewer window; OpenSSH, iproute2 and Slurm for the remote-launch tests)"
    local sudo=""
    [ "$(id -u)" -ne 0 ] && sudo="sudo"
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

# OpenMPI refuses to run as root and to put more ranks than cores on a
# machine unless told; a workstation or CI runner is often both.
mpi_environment() {
    if [ "$(id -u)" -eq 0 ]; then
        export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
    fi
    export OMPI_MCA_rmaps_base_oversubscribe=1
}

# --all-targets on purpose, in the demo too: dev-dependencies change the
# features of shared crates, and a build without them would make the test
# run compile eframe and the rest a second time.
build_release() {
    (cd "$SPARSECAST_ROOT" && cargo build --release --workspace --all-targets --locked)
}

# release_bin: where the binaries are: target/release, or SPARSECAST_BIN_DIR
# (to benchmark another build side by side with this one).
release_bin() {
    echo "${SPARSECAST_BIN_DIR:-$SPARSECAST_ROOT/target/release}"
}

# start_job RANKS STATE_DIR: the MPI job (relay + RANKS render ranks) in the
# background, bounded to 5 minutes; waits until the relay has written its
# endpoint. Sets JOB_PID.
start_job() {
    local ranks=$1 state=$2 bin
    bin="$(release_bin)"
    timeout -k 5 300 mpirun -n 1 "$bin/relay" --state-dir "$state" : -n "$ranks" "$bin/render-node" >"$state/job.log" 2>&1 &
    JOB_PID=$!
    for _ in $(seq 300); do [ -f "$state/endpoint" ] && return 0; sleep 0.1; done
    echo "the relay did not start; its log:" >&2
    cat "$state/job.log" >&2
    return 1
}

# stop_job STATE_DIR: SIGTERM to the relay ends the job cleanly.
stop_job() {
    kill -TERM "$(cat "$1/relay.pid")"
    wait "$JOB_PID" || true
}

# The code each kind of README picture is drawn by (tests left out):
#   render  render-node render's pixels: shading, scene defaults, the colour
#           maps and renderings, the walk, the volumes read
#   window  the viewer window's screenshots: all that, and the viewer
picture_sources() {
    local render="render-node/src/shading render-node/src/scene render-node/src/scene.rs render-node/src/model render-node/src/model.rs protocol/src/rendering protocol/src/rendering.rs sparse-grid/src/ray sparse-grid/src/volume scenes"
    case "$1" in
        render) echo "$render" ;;
        window) echo "$render viewer/src protocol/src/preview.rs protocol/src/assemble.rs" ;;
        *) echo "picture_sources: no kind '$1' (render or window)" >&2; return 2 ;;
    esac
}

# sources_hash KIND: one hash of the content of every tracked file (as it is
# in the work tree) of picture_sources KIND, test files left out: what
# tests/tests/pictures.rs compares with docs/pictures.txt.
sources_hash() {
    local sources
    sources="$(picture_sources "$1")" || return
    # shellcheck disable=SC2086
    (cd "$SPARSECAST_ROOT" && git ls-files -z -- $sources ':!:*tests*' | sort -z \
        | xargs -0 git hash-object | sha256sum | cut -c1-16)
}

# record_picture KIND SCRIPT FILE...: notes in docs/pictures.txt that FILE
# was drawn by SCRIPT from the code of KIND as it is now.
record_picture() {
    local kind=$1 script=$2 hash manifest="$SPARSECAST_ROOT/docs/pictures.txt" file
    shift 2
    hash="$(sources_hash "$kind")"
    touch "$manifest"
    for file in "$@"; do
        file="${file#"$SPARSECAST_ROOT"/}"
        grep -v "^$file " "$manifest" >"$manifest.new" || true
        echo "$file $kind $script $hash" >>"$manifest.new"
        sort "$manifest.new" >"$manifest" && rm "$manifest.new"
    done
}
