#!/usr/bin/env bash
# Relay ingest: pixels per second from the render ranks into the relay,
# with one headless viewer reading the stream. The ranks run with the
# hidden `--flood` hook (a constant pixel per ray, no tracing), so the
# figure is the relay's and MPI's, not the renderer's. One 2048 x 2048
# frame (4.2 M pixels) per run, asked for by a view change once the
# scene's first frame is complete, timed by the relay (epoch start to last
# pixel in); first batch sizes (`--batch-pixels`; later batches grow to 16
# times that) and rank counts interleaved round by round.
#
#   bash scripts/bench-ingest.sh [ROUNDS]
set -euo pipefail
source "$(dirname "$0")/common.sh"
rounds="${1:-3}"
ensure_packages $MPI_PACKAGES
mpi_environment
build_release
bin="$(release_bin)"
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
sed -e 's/width = 256/width = 2048/' -e 's/height = 256/height = 2048/' \
    "$SPARSECAST_ROOT/scenes/blobs.toml" > "$work/scene.toml"
cat > "$work/view.json" <<'JSON'
{"camera":{"eye":[2.0,1.6,2.5],"target":[0.5,0.5,0.5],"up":[0.0,1.0,0.0],"vertical_fov_deg":27.0},"width":2048,"height":2048}
JSON

one_run() {
    local ranks=$1 batch=$2 state
    state="$(mktemp -d -p "$work")"
    timeout -k 5 300 mpirun --bind-to none -n 1 "$bin/relay" --state-dir "$state" --scene "$work/scene.toml" \
        : -n "$ranks" "$bin/render-node" --flood --batch-pixels "$batch" >"$state/job.log" 2>&1 &
    JOB_PID=$!
    for _ in $(seq 300); do [ -f "$state/endpoint" ] && break; sleep 0.1; done
    # Let the scene's own first frame finish, so that no stale batches of it
    # are still queued when the timed frame starts.
    "$bin/viewer" --headless --connect "$(cat "$state/endpoint")" --token-file "$state/token" \
        -o "$state/first.png" >/dev/null
    "$bin/viewer" --headless --connect "$(cat "$state/endpoint")" --token-file "$state/token" \
        --view "$work/view.json" -o "$state/frame.png" \
        | sed -n 's/^frame complete: \([0-9]*\) pixels in \([0-9]*\) ms.*, \([0-9.]*\) bytes\/pixel$/\1 \2 \3/p' \
        | awk '{ printf "%s %s %.1f %s", $1, $2, $1 / $2 / 1000, $3 }'
    stop_job "$state"
}

echo "ranks first_batch round pixels frame_ms Mpx_per_s bytes_per_pixel"
for round in $(seq "$rounds"); do
    for ranks in 1 2; do
        for batch in 256 4096; do
            echo "$ranks $batch $round $(one_run "$ranks" "$batch")"
        done
    done
done
