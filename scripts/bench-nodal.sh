#!/usr/bin/env bash
# Nodal bricks on the MNI152 adaptive grid (scripts/mni152/README.md makes
# mni-adaptive-20.sgrid), side by side with another build in one run: the
# X-ray and volume scenes scripts/mni152/adaptive-{xray,volume}.toml (the
# brain covers about 43 % of the frame's pixels, the box about 90 %), at
# the display tolerance 0.5 and exact, with the default nodal budget, and
# with BUDGETS (MiB; default "0 8192": off, and all of the grid's blocks).
# Each line is render-node's own summary (frame time, terms a ray, nodal
# bricks and their build).
#
# Usage: DATA=DIR [BASE=BIN_DIR] [BUDGETS="0 8192"] scripts/bench-nodal.sh [WIDTH]
#   DIR holds mni-adaptive-20.sgrid; BASE: another build's target/release.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/common.sh"
data=${DATA:?DATA must name the folder with mni-adaptive-20.sgrid}
width=${1:-128}
threads=${THREADS:-2}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The scenes name their data relative to their own folder.
ln -s "$(cd "$data" && pwd)/mni-adaptive-20.sgrid" "$work/mni-adaptive-20.sgrid"
cp "$here"/mni152/adaptive-{xray,volume}.toml "$work/"
echo "== $(date -u +%F) $(nproc) cores, $threads threads, ${width} wide"

# run BIN SCENE ARGS...: one frame, its summary line.
run() {
    local bin=$1 scene=$2
    shift 2
    echo "-- $bin $(basename "$scene") $*"
    "$bin/render-node" render --scene "$work/$scene" --width "$width" --threads "$threads" \
        --force -o "$work/out.exr" "$@" | tail -1
}

for scene in adaptive-xray.toml adaptive-volume.toml; do
    for tolerance in 0.5 0; do
        [ -n "${BASE:-}" ] && run "$BASE" "$scene" --display-tolerance "$tolerance"
        run "$(release_bin)" "$scene" --display-tolerance "$tolerance"
        for budget in ${BUDGETS:-0 8192}; do
            run "$(release_bin)" "$scene" --display-tolerance "$tolerance" --nodal-budget "$budget"
        done
    done
done
