#!/usr/bin/env bash
# The README's gallery: one image per mode from the scenes in scenes/,
# rendered offline (`render-node render`, every core) at SIZE x SIZE
# (default 320) into docs/gallery/. Each line printed is render-node's
# summary (grid, time, walk, error bound).
#
#   bash scripts/gallery.sh [SIZE]
set -euo pipefail
source "$(dirname "$0")/common.sh"
ensure_packages $MPI_PACKAGES
mpi_environment
build_release
bin="$(release_bin)"
size="${1:-320}"
out="$SPARSECAST_ROOT/docs/gallery"
mkdir -p "$out"
work="$(mktemp -d "${TMPDIR:-/tmp}/sparsecast-gallery.XXXXXX")"
trap 'rm -rf "$work"' EXIT
# NAME SCENE [SED]: renders scenes/SCENE, edited by SED, to NAME.png.
shot() {
    sed -e "${3:-}" "$SPARSECAST_ROOT/scenes/$2" >"$work/$1.toml"
    "$bin/render-node" render --scene "$work/$1.toml" --width "$size" --height "$size" --force -o "$out/$1.png" | tail -1
}
shot xray blobs.toml 's/^level = 6/level = 8/; s/^exposure = .*/&\ncolormap = "viridis"/'
shot mip blobs.toml 's/^level = 6/level = 8/; s/^mode = "xray".*/mode = "mip"/; s/^exposure = .*/exposure = 2.0\ncolormap = "inferno"/'
shot volume marschner-lobb-volume.toml
shot iso marschner-lobb-iso.toml
shot blobs-iso blobs-iso.toml
record_picture render scripts/gallery.sh "$out"/{xray,mip,volume,iso,blobs-iso}.png
