#!/usr/bin/env bash
# The viewer window's CPU use when nothing happens: the real window under
# Xvfb (software OpenGL) on the real MPI job (2 render ranks), its CPU time
# read from /proc over 10 s once the default scene's frame is complete; and
# for comparison over 10 s while a long frame (level 10, 1024 x 1024)
# streams in.
#
#   bash scripts/bench-viewer-idle.sh
set -euo pipefail
source "$(dirname "$0")/common.sh"
# shellcheck disable=SC2086
ensure_packages $MPI_PACKAGES $GUI_PACKAGES xvfb xauth
mpi_environment
build_release
bin="$SPARSECAST_ROOT/target/release"
state="$(mktemp -d "${TMPDIR:-/tmp}/sparsecast-idle.XXXXXX")"
trap 'rm -rf "$state"' EXIT
mkdir -m 700 "$state/xdg"

# The window, and its CPU seconds over 10 s after waiting $2 s; run in Xvfb.
# shellcheck disable=SC2016
window='
    "$1" --connect "$(cat "$2/endpoint")" --token-file "$2/token" >/dev/null & viewer=$!
    cpu() { awk -v hz="$(getconf CLK_TCK)" "{ print (\$14 + \$15) / hz }" "/proc/$viewer/stat"; }
    sleep "$3"; before=$(cpu); sleep 10; after=$(cpu)
    kill "$viewer"
    awk -v a="$after" -v b="$before" "BEGIN { printf \"%.2f s of CPU in 10 s (%.1f %%)\n\", a - b, 10 * (a - b) }"'

# measure LABEL WAIT_S [RELAY_ARGS...]
measure() {
    local label=$1 wait_s=$2
    shift 2
    timeout -k 5 300 mpirun -n 1 "$bin/relay" --state-dir "$state" "$@" : -n 2 "$bin/render-node" >"$state/job.log" 2>&1 &
    JOB_PID=$!
    for _ in $(seq 300); do [ -f "$state/endpoint" ] && break; sleep 0.1; done
    echo "$label: $(XDG_RUNTIME_DIR="$state/xdg" WINIT_X11_SCALE_FACTOR=1 timeout -k 5 60 \
        xvfb-run -a -s "-screen 0 760x700x24" bash -c "$window" window "$bin/viewer" "$state" "$wait_s")"
    stop_job "$state"
    rm -f "$state/endpoint"
}

measure "idle, frame complete (default scene)" 8
scene="$state/level10.toml"
sed -e 's/level = 6/level = 10/' -e 's/width = 256/width = 1024/' -e 's/height = 256/height = 1024/' \
    "$SPARSECAST_ROOT/scenes/blobs.toml" >"$scene"
measure "streaming (level 10, 1024 x 1024, frame under way)" 3 --scene "$scene"
