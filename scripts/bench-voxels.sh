#!/usr/bin/env bash
# A real volume rendered as its voxels, side by side with VTK's CPU ray
# caster (what ParaView uses without a GPU) on the same voxels, camera,
# size and threads, in one run: the MNI152 T1 (scripts/mni152-nrrd.py;
# 197 x 233 x 189 u8) with the close-up scenes scripts/mni152/voxels-*.toml
# (the brain covers 63 % of the 512² frame's pixels; the box all of it).
#
# Per mode (X-ray, MIP, volume), exact: sparsecast's frame time on
# `--threads` threads (render-node render's own summary: the rays alone,
# as after a camera change), VTK's re-render after a 0.5-degree turn and
# its first frame, and for MIP the PSNR of VTK's image against sparsecast's
# exact maxima (scripts/compare-mip.py). VTK's fixed-point mapper has no
# additive blend, so the X-ray peer is vtkGPUVolumeRayCastMapper on
# llvmpipe (LP_NUM_THREADS threads). Then the time from `viewer --open` to
# the first complete frame (headless; job start, reading, every ray) against
# VTK's from process start.
#
# Usage: DATA=DIR VTK_PYTHON=VENV/bin/python scripts/bench-voxels.sh [WIDTH]
#   DIR holds mni152-t1.nrrd; VENV has `pip install vtk==9.7.1 numpy OpenEXR`.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
source "$here/common.sh"
mpi_environment
bin="$(release_bin)"
data=${DATA:?DATA must name the folder with mni152-t1.nrrd}
python=${VTK_PYTHON:?VTK_PYTHON must name a Python with vtk, numpy and OpenEXR}
width=${1:-512}
threads=${THREADS:-2}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The scenes name their data relative to their own folder.
ln -s "$(cd "$data" && pwd)/mni152-t1.nrrd" "$work/mni152-t1.nrrd"
cp "$here"/mni152/voxels-*.toml "$work/"
echo "== $(date -u +%F) $(nproc) cores, $threads threads, ${width} wide; $(uname -r)"

peer() {
    LP_NUM_THREADS=$threads timeout -k 5 600 xvfb-run -a "$python" "$here/vtk-peer.py" \
        --volume "$work/mni152-t1.nrrd" --threads "$threads" --width "$width" "$@" | tr '\n' ' '
    echo
}

for mode in xray mip volume; do
    scene="$work/voxels-$mode.toml"
    echo "== $mode"
    "$bin/render-node" render --scene "$scene" --width "$width" --threads "$threads" \
        --force -o "$work/$mode.exr" | tail -1
    case $mode in
        xray) echo -n "vtk gpu (llvmpipe): "; peer --scene "$scene" --mapper gpu ;;
        mip) echo -n "vtk fixed-point: "; peer --scene "$scene" --out "$work/vtk-mip.npy"
             "$python" "$here/compare-mip.py" "$work/mip.exr" "$work/vtk-mip.npy" --range 0 255 ;;
        volume) echo -n "vtk fixed-point: "; peer --scene "$scene" ;;
    esac
done

echo "== viewer --open to the first complete frame (headless, 2 render ranks)"
start=$(date +%s.%N)
timeout -k 5 300 "$bin/viewer" --open "$work/mni152-t1.nrrd" --ranks 2 --headless --force \
    -o "$work/open.png" >/dev/null
echo "viewer --open: $(awk "BEGIN { printf \"%.2f\", $(date +%s.%N) - $start }") s (its default view)"
