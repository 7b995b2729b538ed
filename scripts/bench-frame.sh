#!/usr/bin/env bash
# Frame time and wire cost of the default scene through the whole pipeline
# (MPI job + relay + headless viewer), for 1, 2 and 3 render ranks,
# interleaved so that all rank counts see the same machine noise.
#
#   bash scripts/bench-frame.sh [ROUNDS]
set -euo pipefail
source "$(dirname "$0")/common.sh"
rounds="${1:-3}"
ensure_packages $MPI_PACKAGES
mpi_environment
build_release
bin="$SPARSECAST_ROOT/target/release"

one_frame() {
    local ranks=$1 state
    state="$(mktemp -d)"
    start_job "$ranks" "$state"
    "$bin/viewer" --headless --connect "$(cat "$state/endpoint")" --token-file "$state/token" -o "$state/frame.png" \
        | sed -n 's/^frame complete: \([0-9]*\) pixels in \([0-9]*\) ms.*, \([0-9.]*\) bytes\/pixel$/\1 \2 \3/p'
    stop_job "$state"
    rm -rf "$state"
}

echo "ranks round pixels frame_ms bytes_per_pixel"
for round in $(seq "$rounds"); do
    for ranks in 1 2 3; do
        echo "$ranks $round $(one_frame "$ranks")"
    done
done
