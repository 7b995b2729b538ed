#!/usr/bin/env bash
# viewer --open DATA in a window under Xvfb: seconds from the command to the
# window on screen (xdotool search --sync: mapped, so painted), and to the
# first complete frame of the window's own image size (the viewer's
# "frame complete" line of epoch 1: the job starts at the scene's size in
# epoch 0, and the window's first request is epoch 1). ROUNDS runs (default 3); the
# conversion cache is kept between them, as a user's second open would.
#
#   bash scripts/bench-window-open.sh DATA [ROUNDS]
set -euo pipefail
source "$(dirname "$0")/common.sh"
ensure_packages $MPI_PACKAGES $GUI_PACKAGES
mpi_environment
bin="$(release_bin)"
data="$(realpath "$1")"
rounds="${2:-3}"
for round in $(seq "$rounds"); do
    xvfb-run -a -s "-screen 0 1280x800x24" bash -c '
        export WINIT_X11_SCALE_FACTOR=1; unset WAYLAND_DISPLAY
        start=$(date +%s.%N)
        "$0" --open "$1" --exit-when-done > "$2" 2>&1 &
        viewer=$!
        xdotool search --sync --name "^sparsecast" >/dev/null
        mapped=$(date +%s.%N)
        until grep -q "frame complete: .* (epoch [1-9]" "$2"; do sleep 0.02; done
        done=$(date +%s.%N)
        wait $viewer
        frame=$(grep -o "frame complete: [0-9]* pixels in [0-9]* ms" "$2" | tail -1)
        awk -v s="$start" -v m="$mapped" -v d="$done" -v r="$3" -v f="$frame" \
            "BEGIN { printf \"round %d: window %.2f s, first frame complete %.2f s (%s)\n\", r, m - s, d - s, f }"
    ' "$bin/viewer" "$data" "$(mktemp)" "$round"
done
