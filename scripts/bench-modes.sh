#!/usr/bin/env bash
# Speed against error of every mode (X-ray, MIP, volume, iso-surfaces) on a
# smooth scene (blobs) and a hard one (Marschner-Lobb), levels 8, 10, 12,
# 512 x 512: `render-node accuracy` per case (reference, exact, exact with
# tolerances, sampled at several steps). Fine levels render every STRIDE-th
# pixel in x and y and scale the time (the tool says so in its header).
# Output: target/bench/modes.txt (copy the tables into BENCHMARKS.md).
#
#   bash scripts/bench-modes.sh [LEVEL...]
set -euo pipefail
source "$(dirname "$0")/common.sh"
ensure_packages $MPI_PACKAGES
build_release
cd "$SPARSECAST_ROOT"
levels=("$@")
[ ${#levels[@]} -gt 0 ] || levels=(8 10 12)
out=target/bench/modes.txt
mkdir -p target/bench
{
    echo "# $(date -u +%F) on $(nproc) cores: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
    for level in "${levels[@]}"; do
        stride=$((level <= 8 ? 4 : level <= 10 ? 8 : 16))
        for case in "blobs.toml xray" "blobs.toml mip" "blobs-volume.toml volume" "blobs-iso.toml iso" \
            "marschner-lobb.toml xray" "marschner-lobb.toml mip" "marschner-lobb-volume.toml volume" \
            "marschner-lobb-iso.toml iso"; do
            set -- $case
            echo
            echo "## scenes/$1, mode $2, level $level"
            target/release/render-node accuracy --scene "scenes/$1" --mode "$2" --level "$level" \
                --size 512 --stride "$stride" --steps 256,1024,4096 --tolerances 1e-4,1e-2
        done
    done
} | tee "$out"
