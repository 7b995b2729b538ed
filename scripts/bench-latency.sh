#!/usr/bin/env bash
# Latency from a view change sent by a client to the first pixel of the new
# epoch at that client, on loopback, for 1 and 2 render ranks (default scene,
# default batching: 256 pixels or 20 ms).
#
#   bash scripts/bench-latency.sh [CHANGES]
set -euo pipefail
source "$(dirname "$0")/common.sh"
changes="${1:-200}"
ensure_packages $MPI_PACKAGES
mpi_environment
build_release
bin="$(release_bin)"
for ranks in 1 2; do
    state="$(mktemp -d)"
    start_job "$ranks" "$state"
    echo "render ranks $ranks: $("$bin/viewer" --connect "$(cat "$state/endpoint")" --token-file "$state/token" --latency "$changes")"
    stop_job "$state"
    rm -rf "$state"
done
