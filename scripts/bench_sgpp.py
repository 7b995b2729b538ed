"""SG++'s side of scripts/bench-sgpp.sh: on the regular grid of a basis
(linear or linearBoundary) and level, sampled from genz_gaussian (as sparse_grid::analytic defines it),
time hierarchization and pointwise evaluation (OperationEval, one point at a
time, and OperationMultipleEval, all at once) at the points of a CSV file,
one core. Prints points per second and the sum of the values.

  python bench_sgpp.py BASIS LEVEL POINTS.csv
"""
import sys
import time

import pysgpp
from sgpp_grids import GENZ, sampled

basis, level, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
points = [tuple(map(float, line.split(","))) for line in open(path) if line.strip()]
grid, alpha = sampled(level, GENZ["genz_gaussian"], basis)
started = time.perf_counter()
pysgpp.createOperationHierarchisation(grid).doHierarchisation(alpha)
hierarchize = time.perf_counter() - started

op = pysgpp.createOperationEval(grid)
vectors = [pysgpp.DataVector(list(p)) for p in points]
started = time.perf_counter()
total = sum(op.eval(alpha, v) for v in vectors)
single = len(points) / (time.perf_counter() - started)

matrix = pysgpp.DataMatrix(len(points), 3)
for row, p in enumerate(points):
    for d in range(3):
        matrix.set(row, d, p[d])
result = pysgpp.DataVector(len(points))
started = time.perf_counter()
pysgpp.createOperationMultipleEval(grid, matrix).mult(alpha, result)
multiple = len(points) / (time.perf_counter() - started)
print(
    "SG++ %s level %d: %d points, hierarchize %.4f s, evaluate %.0f points/s (OperationEval), %.0f points/s (OperationMultipleEval), sum %.15e"
    % (basis, level, grid.getSize(), hierarchize, single, multiple, total)
)
