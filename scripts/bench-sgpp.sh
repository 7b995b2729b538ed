#!/usr/bin/env bash
# sparsecast's sparse-grid evaluation and hierarchization against SG++
# (pysgpp 3.3.1) and Tasmanian 8.2, installed into a venv under
# target/bench, in one run, on the same grids (sampled from genz_gaussian)
# and the same 20000 random points, one core each (OMP_NUM_THREADS=1 for
# the peers): interior grids (sparsecast and SG++ `linear`, Tasmanian
# localp-zero: the same point sets) at levels 6 to 12, and boundary grids
# (sparsecast and SG++ linearBoundary; Tasmanian localp-boundary, whose
# levels count differently) at levels 6 to 12. Output:
# target/bench/sgpp.txt.
#
#   bash scripts/bench-sgpp.sh
#
# Tasmanian builds from source (about 10 minutes, once); its build needs
# cmake, which the script puts into the venv with scikit-build.
set -euo pipefail
source "$(dirname "$0")/common.sh"
cd "$SPARSECAST_ROOT"
cargo build --release --locked -p sparse-grid --bin sgrid
venv=target/bench/sgpp-venv
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/pip" install -q pysgpp==3.3.1 "numpy<2"
fi
if ! "$venv/bin/python" -c "import Tasmanian" 2>/dev/null; then
    "$venv/bin/pip" install -q cmake scikit-build setuptools wheel
    PATH="$PWD/$venv/bin:$PATH" "$venv/bin/pip" install -q --no-build-isolation tasmanian==8.2
fi
mkdir -p target/bench
points=target/bench/points-20000.csv
python3 -c "
import random
random.seed(20000)
print('\n'.join('%r,%r,%r' % (random.random(), random.random(), random.random()) for _ in range(20000)))
" >"$points"
{
    echo "# $(date -u +%F) on $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | xargs), one core each"
    peer() { OMP_NUM_THREADS=1 taskset -c 0 "$venv/bin/python" "$@"; }
    for level in 6 8 10 12; do
        taskset -c 0 target/release/sgrid bench --level "$level" --points "$points"
        peer scripts/bench_sgpp.py linear "$level" "$points"
        peer scripts/bench_tasmanian.py interior "$level" "$points"
    done
    for level in 6 8 10 12; do
        taskset -c 0 target/release/sgrid bench --basis linearBoundary --level "$level" --points "$points"
        peer scripts/bench_sgpp.py linearBoundary "$level" "$points"
        peer scripts/bench_tasmanian.py boundary "$level" "$points"
    done
} | tee target/bench/sgpp.txt
