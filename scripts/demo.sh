#!/usr/bin/env bash
# The main job on this machine: builds sparsecast, starts the MPI job (relay
# rank + render ranks) on the built-in default scene, and opens the viewer.
# Without a display it renders headless to out/default.png and out/default.exr.
# Given DATA (a grid file, an SG++ grid and its coefficients, a Tasmanian grid
# file, an NRRD volume, or a raw volume with --dims and --type), it shows that
# instead, with no scene file (`viewer --open`; headless: out/data.png).
# With --scene FILE, the job renders that scene (e.g. scenes/space-time.toml;
# headless: out/scene.png).
#
#   bash scripts/demo.sh [--headless] [--ranks N] [--scene FILE | DATA [COEFFICIENTS]] [--dims X,Y,Z --type T [--big-endian]]
set -euo pipefail
source "$(dirname "$0")/common.sh"

ranks=3
headless=0
data=() raw=() scene=()
while [ $# -gt 0 ]; do
    case "$1" in
        --headless) headless=1 ;;
        --ranks) ranks="${2:?--ranks needs a number}"; shift ;;
        --scene) [ -f "${2:-}" ] || { echo "sparsecast: --scene needs a scene file, got '${2:-}'" >&2; exit 2; }; scene=(--scene "$2"); shift ;;
        --dims | --type) raw+=("$1" "${2:?$1 needs a value}"); shift ;;
        --big-endian) raw+=("$1") ;;
        -*) echo "usage: bash scripts/demo.sh [--headless] [--ranks N] [--scene FILE | DATA [COEFFICIENTS]] [--dims X,Y,Z --type T [--big-endian]]" >&2; exit 2 ;;
        *) [ -f "$1" ] || { echo "sparsecast: no such file '$1'" >&2; exit 2; }; data+=("$1") ;;
    esac
    shift
done
case "$ranks" in ''|*[!0-9]*|0) echo "--ranks must be a positive integer, got '$ranks'" >&2; exit 2 ;; esac
if [ -z "${DISPLAY:-}" ] && [ -z "${WAYLAND_DISPLAY:-}" ]; then
    [ $headless -eq 0 ] && echo "sparsecast: no display (DISPLAY is not set): rendering headless to an image file instead"
    headless=1
fi

packages="$MPI_PACKAGES"
[ $headless -eq 0 ] && packages="$packages $GUI_PACKAGES"
# shellcheck disable=SC2086
ensure_packages $packages
mpi_environment
# SPARSECAST_SKIP_BUILD=1: binaries already built (the tests of this script).
[ -n "${SPARSECAST_SKIP_BUILD:-}" ] || build_release

bin="$(release_bin)"
if [ ${#data[@]} -gt 0 ]; then
    # The viewer starts the job on the data itself and ends it when it closes.
    open=(--open "${data[@]}" "${raw[@]}" --ranks "$ranks")
    if [ $headless -eq 1 ]; then
        mkdir -p out
        exec "$bin/viewer" "${open[@]}" --headless --force -o out/data.png
    fi
    exec "$bin/viewer" "${open[@]}"
fi
state="$(mktemp -d "${TMPDIR:-/tmp}/sparsecast-demo.XXXXXX")"
# This script owns the job: however it ends (the viewer closes, Ctrl+C,
# SIGTERM, SIGHUP, an error), the job ends cleanly and its folder goes.
viewer="" job="" lifeline="" viewer_lifeline=""
cleanup() {
    trap - EXIT INT TERM HUP
    [ -n "$viewer" ] && kill -TERM "$viewer" 2>/dev/null
    [ -n "$viewer_lifeline" ] && exec {viewer_lifeline}>&-
    # The relay ends the job when its standard input ends (every rank
    # finalizes); SIGTERM to the relay does the same; then make sure.
    [ -n "$lifeline" ] && exec {lifeline}>&-
    [ -f "$state/relay.pid" ] && kill -TERM "$(cat "$state/relay.pid")" 2>/dev/null || true
    if [ -n "$job" ]; then
        for _ in $(seq 150); do kill -0 "$job" 2>/dev/null || break; sleep 0.1; done
        kill -TERM "$job" 2>/dev/null || true
    fi
    rm -rf "$state"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM
trap 'exit 129' HUP
echo "sparsecast: starting the MPI job: relay + $ranks render ranks (log: $state/job.log)"
# mpirun reads a pipe whose only writing end this script holds, and
# forwards it to the relay (--watch-stdin): if the script is killed
# outright, the relay sees the pipe end and ends the job. setsid: a
# terminal's Ctrl+C reaches this script, which stops the job cleanly,
# not mpirun, which would abort it.
exec {lifeline}> >(exec setsid timeout -k 5 3600 mpirun --mca btl_vader_backing_directory "$state" \
    -n 1 "$bin/relay" --state-dir "$state" --watch-stdin "${scene[@]}" : -n "$ranks" "$bin/render-node" >"$state/job.log" 2>&1)
job=$!
for _ in $(seq 600); do
    [ -f "$state/endpoint" ] && break
    kill -0 "$job" 2>/dev/null || { cat "$state/job.log" >&2; echo "sparsecast: the MPI job failed to start" >&2; exit 1; }
    sleep 0.1
done
[ -f "$state/endpoint" ] || { cat "$state/job.log" >&2; echo "sparsecast: the relay did not start within 60 s" >&2; exit 1; }
address="$(cat "$state/endpoint")"
echo "sparsecast: relay listening on $address"

# In the background, so that a signal to this script is handled at once;
# reading a pipe whose writing end only this script holds
# (--exit-with-stdin), so that the viewer goes too if the script is killed.
viewer_args=(--exit-with-stdin --connect "$address" --token-file "$state/token")
if [ $headless -eq 1 ]; then
    mkdir -p out
    name=default
    [ ${#scene[@]} -gt 0 ] && name=scene
    viewer_args+=(--headless --force -o "out/$name.png" -o "out/$name.exr")
fi
exec {viewer_lifeline}> >(exec "$bin/viewer" "${viewer_args[@]}" {lifeline}>&-)
viewer=$!
status=0
wait "$viewer" || status=$?
viewer=""
exit $status
