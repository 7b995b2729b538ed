#!/usr/bin/env bash
# Does a client on a 100 KB/s link slow the render ranks down? Frames of a
# 512 x 512 scene (2 render ranks) with and without such a client connected,
# alternating, 6 rounds; the relay's frame time (first to last pixel in,
# as FrameDone reports it) is what the ranks' throughput sets.
#
#   bash scripts/bench-slow-client.sh
set -euo pipefail
source "$(dirname "$0")/common.sh"
ensure_packages $MPI_PACKAGES
mpi_environment
build_release
bin="$(release_bin)"
state="$(mktemp -d "${TMPDIR:-/tmp}/sparsecast-bench.XXXXXX")"
scene="$state/scene.toml"
sed -e 's/^width = 256/width = 512/' -e 's/^height = 256/height = 512/' -e 's/^level = 6/level = 8/' \
    "$SPARSECAST_ROOT/scenes/blobs.toml" >"$scene"
timeout -k 5 600 mpirun -n 1 "$bin/relay" --state-dir "$state" --scene "$scene" : -n 2 "$bin/render-node" >"$state/job.log" 2>&1 &
JOB_PID=$!
for _ in $(seq 300); do [ -f "$state/endpoint" ] && break; sleep 0.1; done
address="$(cat "$state/endpoint")"
frame() { # frame EYE_X [viewer args...]: asks for a view, prints the relay's frame time
    local eye=$1
    shift
    printf '{"camera":{"eye":[%s,1.5,2.6],"target":[0.5,0.5,0.5],"up":[0,1,0],"vertical_fov_deg":26.0},"width":512,"height":512}' "$eye" >"$state/view.json"
    "$bin/viewer" --headless --force --connect "$address" --token-file "$state/token" --view "$state/view.json" -o "$state/out.png" "$@" |
        sed -n 's/.*pixels in \([0-9]*\) ms.*/\1/p'
}
echo "# $(date -u +%F), 2 render ranks, 512 x 512, blobs level 8; relay frame time in ms"
with_slow_client() { # with_slow_client EYE_X: a frame while a 100 KB/s client watches
    "$bin/viewer" --headless --connect "$address" --token-file "$state/token" --max-read-rate 100000 \
        --timeout 600 -o "$state/slow.png" >/dev/null &
    local slow=$!
    sleep 1
    frame "$1"
    kill "$slow" 2>/dev/null || true
    wait "$slow" 2>/dev/null || true
}
# Every frame gets a view of its own (a view the relay is already on would
# not start a frame), all of the same cost: the eye moves by 1e-3. The order
# of the two conditions alternates, so drift cancels.
for round in 1 2 3 4 5 6; do
    a="2.1$((2 * round))0" b="2.1$((2 * round + 1))0"
    if [ $((round % 2)) -eq 1 ]; then
        alone=$(frame "$a")
        with=$(with_slow_client "$b")
    else
        with=$(with_slow_client "$b")
        alone=$(frame "$a")
    fi
    echo "round $round: alone $alone ms, with a 100 KB/s client $with ms"
done
kill -TERM "$(cat "$state/relay.pid")"
wait "$JOB_PID" || true
rm -rf "$state"
