#!/usr/bin/env bash
# The README's window screenshots: the real viewer window under Xvfb
# (1280 x 800 screen, the window at its default size, the frame at its
# image area's), connected to a real job of 2 render ranks, saved by the
# viewer itself once the frame is complete (`--screenshot-when-done`):
#   docs/viewer-xray.png    what demo.sh shows: the built-in default scene (the
#                           blobs' X-ray), with the legend
#   docs/viewer-volume.png  the blobs' volume rendering, transfer-function editor open
#                           (xdotool clicks the toolbar's Settings button first)
#   docs/viewer-space-time.png  a 4D space-time field (scenes/space-time.toml): the
#                           Dimensions settings with the time slider (Settings clicked)
#
#   bash scripts/screenshots.sh
set -euo pipefail
source "$(dirname "$0")/common.sh"
ensure_packages $MPI_PACKAGES $GUI_PACKAGES xvfb xauth xdotool
mpi_environment
build_release
bin="$(release_bin)"
docs="$SPARSECAST_ROOT/docs"
# NAME SCENE SED [XDOTOOL...]: a job on scenes/SCENE edited by SED (no
# SCENE: the built-in default scene, as demo.sh runs it), the window's
# screenshot to docs/NAME.png.
window_shot() {
    local name=$1 scene=$2 edit=$3
    shift 3
    local state scene_args=()
    state="$(mktemp -d "${TMPDIR:-/tmp}/sparsecast-shot.XXXXXX")"
    if [ -n "$scene" ]; then
        sed -e "$edit" "$SPARSECAST_ROOT/scenes/$scene" >"$state/scene.toml"
        scene_args=(--scene "$state/scene.toml")
    fi
    timeout -k 5 300 mpirun -n 1 "$bin/relay" --state-dir "$state" "${scene_args[@]}" : -n 2 "$bin/render-node" >"$state/job.log" 2>&1 &
    local job=$!
    for _ in $(seq 600); do [ -f "$state/endpoint" ] && break; sleep 0.1; done
    cat >"$state/window.sh" <<SCRIPT
"$bin/viewer" --connect "$(cat "$state/endpoint")" --token-file "$state/token" --force --screenshot-when-done "$docs/$name.png" &
viewer=\$!
window=\$(xdotool search --sync --name '^sparsecast( |\$)' | head -1)
sleep 1
$*
wait \$viewer
SCRIPT
    timeout -k 5 240 xvfb-run -a -s '-screen 0 1280x800x24' bash "$state/window.sh" | grep screenshot || true
    kill -TERM "$(cat "$state/relay.pid")"
    wait "$job" || true
    rm -rf "$state"
}
window_shot viewer-xray "" ""
window_shot viewer-volume blobs-volume.toml \
    's/^level = 6/level = 8/; s/^width = .*/width = 560/; s/^height = .*/height = 560/' \
    'xdotool mousemove --window $window 522 123 click 1'
window_shot viewer-space-time space-time.toml \
    's/^width = .*/width = 560/; s/^height = .*/height = 560/' \
    'xdotool mousemove --window $window 522 123 click 1'
record_picture window scripts/screenshots.sh "$docs"/viewer-{xray,volume,space-time}.png
