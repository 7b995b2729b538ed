"""Evaluation speed side by side in one run, d-dimensional grids: SG++'s
OperationEval (one point at a time) and OperationMultipleEval (all at once)
against sparsecast's NdGrid::evaluate_batch on one thread, on the same grid
(SG++'s regular grid sampled from genz_gaussian, as sparse_grid::nd::functions
defines it, hierarchized by SG++ and imported by sparsecast with
sgpp::import_nd) at the same random points. Each configuration runs SG++,
then sparsecast (the ignored test `bench_evaluate_batch` of
tests/sgpp_nd.rs), then SG++ again, each pinned to core 0 where `taskset`
exists; the best of the two SG++ runs is reported. The sums of the values
must agree (it is one interpolant).

  target/sgpp/bin/python scripts/bench_sgpp_nd.py [POINTS]

POINTS: evaluation points per configuration (default 2000).
"""
import os
import random
import shutil
import subprocess
import sys
import tempfile
import time

import pysgpp
from sgpp_grids import genz_gaussian_nd, hierarchized

ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
# 3D first: the same NdGrid code against the ratio of the specialised 3D grid.
CONFIGS = [(3, "linear", 10), (6, "linear", 8), (6, "linearBoundary", 4), (6, "modlinear", 8), (10, "linear", 6), (10, "modlinear", 6)]
def pinned(command):
    return (["taskset", "-c", "0"] if shutil.which("taskset") else []) + command


def sgpp_rates(grid, alpha, points):
    """SG++'s points/s with OperationEval and OperationMultipleEval, and the sum."""
    d = grid.getStorage().getDimension()
    op = pysgpp.createOperationEval(grid)
    vectors = [pysgpp.DataVector(list(p)) for p in points]
    started = time.perf_counter()
    total = sum(op.eval(alpha, v) for v in vectors)
    single = len(points) / (time.perf_counter() - started)
    matrix = pysgpp.DataMatrix(len(points), d)
    for row, p in enumerate(points):
        for j in range(d):
            matrix.set(row, j, p[j])
    result = pysgpp.DataVector(len(points))
    started = time.perf_counter()
    pysgpp.createOperationMultipleEval(grid, matrix).mult(alpha, result)
    multiple = len(points) / (time.perf_counter() - started)
    return single, multiple, total


if len(sys.argv) == 3 and sys.argv[1] == "--sgpp":
    # One SG++ timing run (pinned by the parent) of the grid at this stem.
    stem = sys.argv[2]
    grid = pysgpp.Grid.unserialize(open(stem + ".grid").read())
    text = open(stem + ".alpha").read().strip()
    alpha = pysgpp.DataVector([float(t) for t in text[1:-1].split(",")])
    points = [tuple(map(float, line.split(","))) for line in open(stem + ".csv") if line.strip()]
    print("%r %r %r" % sgpp_rates(grid, alpha, points))
    sys.exit(0)

count = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
work = tempfile.mkdtemp(prefix="sparsecast-bench-nd-")
subprocess.run(["cargo", "test", "--release", "-p", "sparse-grid", "--test", "sgpp_nd", "--no-run"], cwd=ROOT, check=True)
print("| d | basis | level | grid points | eval points | sparsecast evaluate_batch (1 thread) | SG++ OperationEval | SG++ OperationMultipleEval | vs SG++ best | sums (sparsecast, SG++) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
rng = random.Random(7)
for d, basis, level in CONFIGS:
    grid, alpha = hierarchized(level, genz_gaussian_nd, basis, d)
    stem = os.path.join(work, "d%d-%s-l%d" % (d, basis, level))
    open(stem + ".grid", "w").write(grid.serialize())
    open(stem + ".alpha", "w").write(alpha.toString())
    with open(stem + ".csv", "w") as out:
        for _ in range(count):
            out.write(",".join(repr(rng.random()) for _ in range(d)) + "\n")
    runs = []
    for side in ("sgpp", "ours", "sgpp"):
        if side == "sgpp":
            command = [sys.executable, __file__, "--sgpp", stem]
            out = subprocess.run(pinned(command), capture_output=True, text=True, check=True).stdout
            runs.append(("sgpp", tuple(map(float, out.split()))))
        else:
            env = dict(os.environ, SGPP_ND_BENCH=stem)
            command = ["cargo", "test", "-q", "--release", "-p", "sparse-grid", "--test", "sgpp_nd", "--",
                       "--ignored", "--nocapture", "--exact", "bench_evaluate_batch"]
            out = subprocess.run(pinned(command), cwd=ROOT, env=env, capture_output=True, text=True, check=True).stdout
            line = next(l for l in out.splitlines() if l.startswith("sparsecast "))
            runs.append(("ours", tuple(map(float, line.split()[1:]))))
    ours = [r for s, r in runs if s == "ours"][0]
    sgpp = [r for s, r in runs if s == "sgpp"]
    single = max(r[0] for r in sgpp)
    multiple = max(r[1] for r in sgpp)
    print("| %d | %s | %d | %d | %d | %.3g /s | %.3g /s | %.3g /s | %.1fx | %.15e, %.15e |" % (
        d, basis, level, grid.getSize(), count, ours[0], single, multiple, ours[0] / max(single, multiple), ours[1], sgpp[0][2]))
shutil.rmtree(work)
