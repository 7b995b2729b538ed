#!/usr/bin/env bash
# Speed against error of the local (per brick) walk, side by side with the
# global walk it replaces (`render-node render --global-walk`), in one run:
# the built-in blobs and Marschner-Lobb at level 12 (512x512 X-ray; every
# mode of Marschner-Lobb at 256x256), at the display tolerance (half an
# 8-bit step) and exact; frame time against level (8, 10, 12, 14; 128x128)
# at the display tolerance; and, if given, the scenes in DATA_SCENES (e.g.
# the MNI152 adaptive grid: scripts/mni152-nrrd.py, then `sgrid build`).
# Each line is render-node's own summary (time, walk, error bound).
#
# Usage: scripts/bench-local-walk.sh [quick]   (quick: skip levels 14)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/common.sh"
bin="$(release_bin)/render-node"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
threads=${THREADS:-2}

# scene FILE LEVEL SIZE [MODE]: a copy of scenes/FILE at LEVEL and SIZE.
scene() {
    local out="$work/$(basename "$1" .toml)-$2-$3.toml"
    sed -e "s/^level = .*/level = $2/" -e "s/^width = .*/width = $3/" \
        -e "s/^height = .*/height = $3/" "$here/../scenes/$1" > "$out"
    echo "$out"
}

# run SCENE ARGS...: one frame, its summary line.
run() {
    local scene=$1; shift
    echo "== $(basename "$scene") $*"
    "$bin" render --scene "$scene" --output "$work/out.png" --threads "$threads" "$@" | tail -1
}

# side SCENE: the local walk at the display tolerance and exact, and the
# global walk exact (the walk before local tables).
side() {
    run "$1" --display-tolerance 0.5
    run "$1" --display-tolerance 0
    run "$1" --display-tolerance 0 --global-walk
}

echo "# $(date -u +%F) $(uname -n), $(nproc) cores, $threads threads"
side "$(scene blobs.toml 12 512)"
side "$(scene marschner-lobb.toml 12 512)"
for f in marschner-lobb.toml marschner-lobb-volume.toml marschner-lobb-iso.toml; do
    side "$(scene $f 12 256)"
done
mip=$(scene marschner-lobb.toml 12 256)
sed -i 's/^mode = .*/mode = "mip"/' "$mip"
side "$mip"
levels="8 10 12 14"
[[ ${1:-} == quick ]] && levels="8 10 12"
for f in blobs.toml marschner-lobb.toml; do
    for level in $levels; do
        run "$(scene $f "$level" 128)" --display-tolerance 0.5
        run "$(scene $f "$level" 128)" --display-tolerance 0 --global-walk
    done
done
for s in ${DATA_SCENES:-}; do
    run "$s" --display-tolerance 0.5
    run "$s" --display-tolerance 0
done
