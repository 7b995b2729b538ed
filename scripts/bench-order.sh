#!/usr/bin/env bash
# Issue 5's figures: load balance of every selection function for 2..256
# render ranks on 512 x 512 (synthetic cost maps and a real render's per-ray
# cost), the plot docs/balance.png, preview quality (PSNR against the final
# image) on two scenes, and the paper's distribution pictures in docs/order/.
# No MPI job: the order is pure arithmetic and the renders are local.
#
#   bash scripts/bench-order.sh
set -euo pipefail
source "$(dirname "$0")/common.sh"
ensure_packages $MPI_PACKAGES python3-venv
mpi_environment
build_release
bin="$SPARSECAST_ROOT/target/release"
out="$SPARSECAST_ROOT/target/bench"
mkdir -p "$out"

"$bin/render-node" balance --width 512 --height 512 --min-ranks 2 --max-ranks 256 --csv "$out/balance.csv"

# matplotlib only draws the plot; it lives in a venv under target/.
if [ ! -x "$out/venv/bin/python" ]; then
    python3 -m venv "$out/venv"
    "$out/venv/bin/pip" install -q "matplotlib==3.10.*"
fi
"$out/venv/bin/python" "$SPARSECAST_ROOT/scripts/plot_balance.py" "$out/balance.csv" "$SPARSECAST_ROOT/docs/balance.png"

for scene in "" "$SPARSECAST_ROOT/scenes/marschner-lobb.toml"; do
    "$bin/render-node" preview --size 512 --ranks 4 ${scene:+--scene "$scene"}
done

for case in "64 4" "64 5" "65 5"; do
    set -- $case
    for selector in const linear tiles two_adic best; do
        "$bin/render-node" order --width "$1" --height "$1" --ranks "$2" --selector "$selector" \
            --png "$SPARSECAST_ROOT/docs/order/${1}x${1}-${2}ranks-${selector}.png"
    done
done
