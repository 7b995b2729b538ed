#!/usr/bin/env bash
# Points against accuracy: adaptive grids (surplus refinement to a
# tolerance, from level 2) against regular grids, linearBoundary basis, on
# a smooth (genz_gaussian), a kinked (genz_continuous) and a discontinuous
# (genz_discontinuous) function. Each line: grid, points, max and RMS error
# at 100000 random points (`sgrid error`). Output: target/bench/adaptive.txt.
#
#   bash scripts/bench-adaptive.sh
set -euo pipefail
source "$(dirname "$0")/common.sh"
cd "$SPARSECAST_ROOT"
cargo build --release --locked -p sparse-grid --bin sgrid
sgrid=target/release/sgrid
dir=target/bench/adaptive
mkdir -p "$dir"
{
    echo "# $(date -u +%F) on $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs)"
    for f in genz_gaussian genz_continuous genz_discontinuous; do
        for level in 6 8 10; do
            "$sgrid" build --force --function "$f" --basis linearBoundary --level "$level" -o "$dir/$f-$level.sgrid" >/dev/null
            echo "$f regular level $level: $("$sgrid" info "$dir/$f-$level.sgrid" | grep -o 'points .*' | head -1 | xargs), $("$sgrid" error "$dir/$f-$level.sgrid" --function "$f" | grep -o 'max error.*')"
        done
        for tolerance in 1e-2 1e-3 1e-4; do
            "$sgrid" build --force --function "$f" --basis linearBoundary --tolerance "$tolerance" --adaptive --min-level 2 -o "$dir/$f-$tolerance.sgrid" 2>/dev/null | grep -o 'adaptive (finest level [0-9]*)' | tr '\n' ' '
            echo "$f tolerance $tolerance: $("$sgrid" info "$dir/$f-$tolerance.sgrid" | grep -o 'points .*' | head -1 | xargs), $("$sgrid" error "$dir/$f-$tolerance.sgrid" --function "$f" | grep -o 'max error.*')"
        done
    done
} | tee target/bench/adaptive.txt
