"""Evaluation speed side by side in one run, d-dimensional grids: SG++'s
OperationEval (one point at a time) and OperationMultipleEval (all at once)
and Tasmanian's evaluateBatch against sparsecast's NdGrid::evaluate_batch
on one thread, on the same grid (SG++'s regular grid sampled from
genz_gaussian, as sparse_grid::nd::functions defines it, hierarchized by
SG++ and imported by sparsecast with sgpp::import_nd) at the same random
points. Each configuration runs SG++, then sparsecast (the ignored test
`bench_evaluate_batch` of tests/sgpp_nd.rs), then Tasmanian, then SG++
again, then Tasmanian again, each pinned to core 0 where `taskset` exists,
the peers with OMP_NUM_THREADS=1; the best of the two SG++ runs and of the
two Tasmanian runs is reported. The sums of the values must agree (it is one
interpolant): to 1e-12 relative where Tasmanian runs, sparsecast's, SG++'s
and Tasmanian's pairwise; to 1e-10 for the other bases, whose sums over
random points are small against their large, cancelling surpluses
(modlinear: 6D level 8 on 20 points sums to 6.4e-3 and the two sums
differ by 2.4e-12 relative). The script says so loudly and exits 1 after
the table if any pair does not agree.

Tasmanian (8.2) runs for the `linear` configurations only: its rule
localp-zero at depth level - 1, order 1, with its domain transformed to
[0,1]^d (setDomainTransform), is SG++'s regular `linear` grid of that
level, the same points (checked: the count and the point set) and the same
hat functions, loaded with genz_gaussian's values at its points
(getNeededPoints / loadNeededPoints, Tasmanian computes its own surpluses)
and evaluated with evaluateBatch. modlinear has no Tasmanian equal (its
outermost hats extrapolate linearly to the boundary; localp-zero's hats
vanish there, localp's and localp-boundary's need boundary points), and
linearBoundary neither: Tasmanian's localp-boundary has its 1D points and
hats but counts levels differently (scripts/bench_tasmanian.py), so no
depth gives SG++'s linearBoundary point set (6D: depths 1 to 7 have 256,
880, 2768, 8204, 23288, 63953 and 171053 points, SG++'s level 4 has 49761)
and it is another interpolant. Those rows show "—" in the Tasmanian
columns. Where `import Tasmanian` fails, the script says so on stderr and
above and below the table, and the Tasmanian columns read "not installed".

  python3 -m venv /work/venvs/bench
  /work/venvs/bench/bin/pip install pysgpp==3.3.1 "numpy<2" cmake scikit-build setuptools wheel
  PATH=/work/venvs/bench/bin:$PATH pip install --no-build-isolation tasmanian==8.2   # builds, ~10 min
  /work/venvs/bench/bin/python scripts/bench_sgpp_nd.py [POINTS]

POINTS: evaluation points per configuration (default 2000).
"""
import importlib.metadata
import itertools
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
# Tasmanian's equal of SG++'s regular grid of LEVEL, by SG++ basis (see above).
TASMANIAN_RULE = {"linear": ("localp-zero", lambda level: level - 1)}
TOLERANCE = 1e-12  # the sums' relative agreement where Tasmanian runs
LOOSE_TOLERANCE = 1e-10  # the others (see above)


def pinned(command):
    return (["taskset", "-c", "0"] if shutil.which("taskset") else []) + command


def peer_env():
    return dict(os.environ, OMP_NUM_THREADS="1")


def read_stem(stem):
    grid = pysgpp.Grid.unserialize(open(stem + ".grid").read())
    points = [tuple(map(float, line.split(","))) for line in open(stem + ".csv") if line.strip()]
    return grid, points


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


def tasmanian_rate(stem, basis, level):
    """Tasmanian's grid equal to SG++'s at this stem (the count and the point
    set checked), loaded with genz_gaussian's values at its points; its
    points/s with evaluateBatch, the sum of the values, its point count."""
    import numpy as np
    import Tasmanian

    sgpp_grid, points = read_stem(stem)
    storage = sgpp_grid.getStorage()
    d = storage.getDimension()
    rule, depth = TASMANIAN_RULE[basis]
    depth = depth(level)
    grid = Tasmanian.makeLocalPolynomialGrid(d, 1, depth, 1, rule)
    grid.setDomainTransform(np.array([[0.0, 1.0]] * d))  # Tasmanian's default is [-1, 1]^d
    if grid.getNumNeeded() != sgpp_grid.getSize():
        sys.exit("Tasmanian %s depth %d in %dD has %d points, SG++'s %s level %d has %d: not one grid"
                 % (rule, depth, d, grid.getNumNeeded(), basis, level, sgpp_grid.getSize()))
    needed = grid.getNeededPoints()
    ours = {tuple(storage.getCoordinate(storage.getPoint(i), j) for j in range(d)) for i in range(sgpp_grid.getSize())}
    theirs = {tuple(float(c) for c in x) for x in needed}
    if ours != theirs:
        sys.exit("Tasmanian %s depth %d in %dD: %d of its points are not SG++'s %s level %d points"
                 % (rule, depth, d, len(theirs - ours), basis, level))
    grid.loadNeededPoints(np.array([[genz_gaussian_nd(x)] for x in needed]))
    x = np.ascontiguousarray(np.array(points, dtype=np.float64))
    started = time.perf_counter()
    result = grid.evaluateBatch(x)
    rate = len(points) / (time.perf_counter() - started)
    return rate, float(result.sum()), grid.getNumPoints(), grid.getAccelerationType(), grid.isOpenMPEnabled()


if len(sys.argv) == 3 and sys.argv[1] == "--sgpp":
    # One SG++ timing run (pinned by the parent) of the grid at this stem.
    stem = sys.argv[2]
    grid, points = read_stem(stem)
    text = open(stem + ".alpha").read().strip()
    alpha = pysgpp.DataVector([float(t) for t in text[1:-1].split(",")])
    print("%r %r %r" % sgpp_rates(grid, alpha, points))
    sys.exit(0)

if len(sys.argv) == 5 and sys.argv[1] == "--tasmanian":
    # One Tasmanian timing run (pinned by the parent, OMP_NUM_THREADS=1).
    rate, total, count, accel, omp = tasmanian_rate(sys.argv[2], sys.argv[3], int(sys.argv[4]))
    print("%r %r %d %s %s" % (rate, total, count, accel, omp))
    sys.exit(0)

try:
    import Tasmanian

    TASMANIAN = "Tasmanian %s (%s)" % (importlib.metadata.version("tasmanian"), os.path.dirname(Tasmanian.__file__))
    TASMANIAN_MISSING = None
except Exception as error:  # ImportError, or OSError where its .so does not load
    TASMANIAN, TASMANIAN_MISSING = None, "%s: %s" % (type(error).__name__, error)

count = int(sys.argv[1]) if len(sys.argv) > 1 else 2000
work = tempfile.mkdtemp(prefix="sparsecast-bench-nd-")
subprocess.run(["cargo", "test", "--release", "-p", "sparse-grid", "--test", "sgpp_nd", "--no-run"], cwd=ROOT, check=True)
if TASMANIAN_MISSING:
    banner = "*** Tasmanian not installed (import Tasmanian failed with %s, in %s): its columns read 'not installed' ***" % (
        TASMANIAN_MISSING, sys.executable)
    print(banner, file=sys.stderr)
    print(banner)
print("| d | basis | level | grid points | eval points | sparsecast evaluate_batch (1 thread) | SG++ OperationEval | SG++ OperationMultipleEval | Tasmanian evaluateBatch | vs SG++ best | vs Tasmanian | sums (sparsecast, SG++, Tasmanian) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
sys.stdout.flush()
rng = random.Random(7)
failures, notes = [], set()
for d, basis, level in CONFIGS:
    grid, alpha = hierarchized(level, genz_gaussian_nd, basis, d)
    stem = os.path.join(work, "d%d-%s-l%d" % (d, basis, level))
    open(stem + ".grid", "w").write(grid.serialize())
    open(stem + ".alpha", "w").write(alpha.toString())
    with open(stem + ".csv", "w") as out:
        for _ in range(count):
            out.write(",".join(repr(rng.random()) for _ in range(d)) + "\n")
    with_tasmanian = basis in TASMANIAN_RULE and not TASMANIAN_MISSING
    runs = []
    for side in ("sgpp", "ours", "tasmanian", "sgpp", "tasmanian"):
        if side == "sgpp":
            command = [sys.executable, __file__, "--sgpp", stem]
            out = subprocess.run(pinned(command), env=peer_env(), capture_output=True, text=True, check=True).stdout
            runs.append(("sgpp", tuple(map(float, out.split()))))
        elif side == "tasmanian":
            if not with_tasmanian:
                continue
            command = [sys.executable, __file__, "--tasmanian", stem, basis, str(level)]
            done = subprocess.run(pinned(command), env=peer_env(), capture_output=True, text=True)
            if done.returncode != 0:
                sys.exit("Tasmanian run failed (%s):\n%s%s" % (" ".join(command), done.stdout, done.stderr))
            rate, total, points, accel, omp = done.stdout.split()
            runs.append(("tasmanian", (float(rate), float(total), int(points))))
            notes.add("Tasmanian acceleration %s, OpenMP enabled %s (OMP_NUM_THREADS=1, one core)" % (accel, omp))
        else:
            env = dict(os.environ, SGPP_ND_BENCH=stem)
            command = ["cargo", "test", "-q", "--release", "-p", "sparse-grid", "--test", "sgpp_nd", "--",
                       "--ignored", "--nocapture", "--exact", "bench_evaluate_batch"]
            out = subprocess.run(pinned(command), cwd=ROOT, env=env, capture_output=True, text=True, check=True).stdout
            line = next(l for l in out.splitlines() if l.startswith("sparsecast "))
            runs.append(("ours", tuple(map(float, line.split()[1:]))))
    ours = [r for s, r in runs if s == "ours"][0]
    sgpp = [r for s, r in runs if s == "sgpp"]
    tasm = [r for s, r in runs if s == "tasmanian"]
    single = max(r[0] for r in sgpp)
    multiple = max(r[1] for r in sgpp)
    sums = [("sparsecast", ours[1]), ("SG++", sgpp[0][2])]
    if tasm:
        if any(r[2] != grid.getSize() for r in tasm):
            sys.exit("%dD %s level %d: Tasmanian has %s points, SG++ %d" % (d, basis, level, [r[2] for r in tasm], grid.getSize()))
        sums.append(("Tasmanian", tasm[0][1]))
        best = max(r[0] for r in tasm)
        tasm_rate, vs_tasm, tasm_sum = "%.3g /s" % best, "%.1fx" % (ours[0] / best), ", %.15e" % tasm[0][1]
    elif basis in TASMANIAN_RULE:
        tasm_rate, vs_tasm, tasm_sum = "not installed", "not installed", ", not installed"
    else:
        tasm_rate, vs_tasm, tasm_sum = "—", "—", ", —"
    tolerance = TOLERANCE if basis in TASMANIAN_RULE else LOOSE_TOLERANCE
    for (name, value), (other, reference) in itertools.combinations(sums, 2):
        if abs(value - reference) > tolerance * max(abs(value), abs(reference)):
            failures.append("%dD %s level %d: %s's sum %.17e against %s's %.17e (relative %.2e, allowed %g)" % (
                d, basis, level, name, value, other, reference,
                abs(value - reference) / max(abs(value), abs(reference)), tolerance))
    print("| %d | %s | %d | %d | %d | %.3g /s | %.3g /s | %.3g /s | %s | %.1fx | %s | %.15e, %.15e%s |" % (
        d, basis, level, grid.getSize(), count, ours[0], single, multiple, tasm_rate,
        ours[0] / max(single, multiple), vs_tasm, ours[1], sgpp[0][2], tasm_sum))
    sys.stdout.flush()
shutil.rmtree(work)
print()
print("%s, pysgpp %s, %d eval points per configuration" % (
    TASMANIAN or "Tasmanian not installed", importlib.metadata.version("pysgpp"), count))
for note in sorted(notes):
    print(note)
if TASMANIAN_MISSING:
    print(banner)
    print(banner, file=sys.stderr)
if failures:
    for failure in failures:
        print("*** SUMS DISAGREE: " + failure, file=sys.stderr)
        print("*** SUMS DISAGREE: " + failure)
    sys.exit(1)
