"""Tasmanian's side of scripts/bench-sgpp.sh: a local polynomial grid of
order 1 sampled from genz_gaussian; times loading the values (Tasmanian
computes its hierarchical surpluses then) and evaluateBatch at the points
of a CSV file, one core. Prints points per second and the sum of the
values.

  python bench_tasmanian.py interior|boundary LEVEL POINTS.csv

interior: rule localp-zero at depth LEVEL - 1, the same 3D point set as
SG++'s regular `linear` grid of LEVEL (47103 points at level 10).
boundary: rule localp-boundary at depth LEVEL, the same finest spacing
2^-LEVEL as sparsecast's linearBoundary grid of LEVEL; Tasmanian counts
boundary levels differently, so the point counts differ (both printed).
"""
import sys
import time

import numpy as np
import Tasmanian
from sgpp_grids import GENZ

kind, level, path = sys.argv[1], int(sys.argv[2]), sys.argv[3]
points = np.loadtxt(path, delimiter=",")
rule, depth = {"interior": ("localp-zero", level - 1), "boundary": ("localp-boundary", level)}[kind]
grid = Tasmanian.makeLocalPolynomialGrid(3, 1, depth, 1, rule)
grid.setDomainTransform(np.array([[0.0, 1.0]] * 3))  # Tasmanian's default is [-1, 1]^3
needed = grid.getNeededPoints()
values = np.array([[GENZ["genz_gaussian"](x)] for x in needed])
started = time.perf_counter()
grid.loadNeededPoints(values)
load = time.perf_counter() - started
started = time.perf_counter()
result = grid.evaluateBatch(points)
rate = len(points) / (time.perf_counter() - started)
print(
    "Tasmanian %s (%s depth %d) level %d: %d points, load values (surpluses) %.4f s, evaluate %.0f points/s (evaluateBatch), sum %.15e"
    % (kind, rule, depth, level, grid.getNumPoints(), load, rate, result.sum())
)
