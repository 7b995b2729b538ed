#!/usr/bin/env bash
# Peak memory and time of `sgrid prepare` on a 512³ u8 volume (the
# make-phantom.py CT-like phantom, raw and gzip NRRD): a conversion (cache
# miss) and a cache hit, which hashes the input once. With BASE=DIR, the
# sgrid in DIR is measured beside this build's, alternating, in one run.
#
#   bash scripts/bench-prepare.sh [SIZE]        (default 512)
#   BASE=/work/base/target/release bash scripts/bench-prepare.sh
set -euo pipefail
cd "$(dirname "$0")/.."
size=${1:-512}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 scripts/make-phantom.py "$size" "$work/phantom.nrrd"
python3 scripts/make-phantom.py "$size" "$work/phantom-gz.nrrd" --gzip
ls -l "$work"/*.nrrd | awk '{print $5, $9}'
# measure LABEL SGRID ARGS...: wall time and peak RSS (with children).
measure() {
    local label=$1
    shift
    python3 - "$label" "$@" <<'PY'
import resource, subprocess, sys, time
label, command = sys.argv[1], sys.argv[2:]
started = time.time()
done = subprocess.run(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
seconds = time.time() - started
peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss * 1024
print(f"{label}: exit {done.returncode}, {seconds:.2f} s, peak {peak / 2**20:.0f} MiB")
PY
}
voxels=$((size * size * size))
echo "voxels: $voxels"
for bin in ${BASE:+"$BASE"} target/release; do
    for volume in phantom phantom-gz; do
        cache="$work/cache-$(echo "$bin" | tr / _)-$volume"
        measure "$bin $volume miss" "$bin/sgrid" prepare --cache "$cache" "$work/$volume.nrrd"
        measure "$bin $volume hit" "$bin/sgrid" prepare --cache "$cache" "$work/$volume.nrrd"
    done
done
