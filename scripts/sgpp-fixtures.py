"""Makes the SG++ fixtures of sparse-grid/tests/fixtures with SG++ itself
(pysgpp 3.3.1), the oracle for `sgrid import-sgpp` / `export-sgpp`:

  python3 -m venv target/sgpp && target/sgpp/bin/pip install pysgpp==3.3.1 "numpy<2"
  target/sgpp/bin/python scripts/sgpp-fixtures.py [EXPORTED.grid EXPORTED.alpha]

Writes linear-l4.grid and linear-l4.alpha (a regular level-4 `linear` grid,
hierarchized from a smooth function) and linear-l4.evals (points and SG++'s
OperationEval values there), the same at level 3 for linearBoundary and
modlinear; and BASIS-hard-points.csv for the three bases: SG++'s values of
regular grids of levels 2 to 10, hierarchized from a smooth, a
kinked and a discontinuous Genz function (the same definitions as
sparse_grid::analytic), at hard points: grid points, dyadic planes, faces,
edges and corners of the cube, x = 1 - 2^-20 and the next float after 0.5. Given a grid and coefficients exported by
sparsecast, it instead loads them in SG++ and prints its values at the same
points, to compare with `sgrid eval`.
"""
import math
import os
import sys

import pysgpp
from sgpp_grids import GENZ, hierarchized, refined

HERE = os.path.join(os.path.dirname(__file__), "..", "sparse-grid", "tests", "fixtures")
POINTS = [(0.3, 0.6, 0.2), (0.71, 0.05, 0.93), (0.5, 0.5, 0.5), (0.125, 0.875, 0.4375), (0.99, 0.01, 0.5)]


def f(x):
    return math.sin(3 * x[0]) * (1 + x[1] * x[1]) * math.exp(2 * x[2])


def evaluate(grid, alpha):
    op = pysgpp.createOperationEval(grid)
    return [op.eval(alpha, pysgpp.DataVector(list(p))) for p in POINTS]


if len(sys.argv) == 3:
    grid = pysgpp.Grid.unserialize(open(sys.argv[1]).read())
    # pysgpp has no DataVector parser; the text is plain scientific notation.
    text = open(sys.argv[2]).read().strip()
    alpha = pysgpp.DataVector([float(t) for t in text[1:-1].split(",")])
    for p, v in zip(POINTS, evaluate(grid, alpha)):
        print(*p, repr(v))
    sys.exit(0)

def write_grid(name, grid, alpha):
    """NAME.grid, NAME.alpha and NAME.evals (points and SG++'s values)."""
    with open(os.path.join(HERE, name + ".grid"), "w") as out:
        out.write(grid.serialize())
    with open(os.path.join(HERE, name + ".alpha"), "w") as out:
        out.write(alpha.toString())
    with open(os.path.join(HERE, name + ".evals"), "w") as out:
        for p, v in zip(POINTS, evaluate(grid, alpha)):
            out.write("%r %r %r %r\n" % (p[0], p[1], p[2], v))


write_grid("linear-l4", *hierarchized(4, f))
for basis in ("linearBoundary", "modlinear"):
    write_grid(basis + "-l3", *hierarchized(3, f, basis))

NEXT = math.nextafter(0.5, 1.0)
HARD = [
    (0.5, 0.5, 0.5), (0.25, 0.75, 0.5), (0.375, 0.625, 0.125),  # grid points
    (0.5, 0.3, 0.7), (0.3, 0.25, 0.9), (0.6, 0.45, 0.0625),  # on dyadic planes
    (0.0, 0.4, 0.6), (1.0, 0.4, 0.6), (0.3, 0.0, 1.0), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (0.0, 1.0, 0.5),
    (1 - 2.0 ** -20, 0.5, 0.5), (NEXT, NEXT, NEXT), (0.55, 0.45, 0.5), (0.71, 0.05, 0.93),
]
for basis in ("linear", "linearBoundary", "modlinear"):
    with open(os.path.join(HERE, basis + "-hard-points.csv"), "w") as out:
        out.write("# function,level,x,y,z,SG++ value (pysgpp 3.3.1, scripts/sgpp-fixtures.py)\n")
        for name, g in GENZ.items():
            for level in range(2, 11):
                grid, alpha = hierarchized(level, g, basis)
                op = pysgpp.createOperationEval(grid)
                for x in HARD:
                    value = op.eval(alpha, pysgpp.DataVector(list(x)))
                    out.write("%s,%d,%r,%r,%r,%r\n" % (name, level, x[0], x[1], x[2], value))

# Adaptive grids: SG++'s surplus refinement of each basis and function.
# adaptive-BASIS.grid/.alpha hold the kinked function's grid as SG++ writes
# it; adaptive-points.csv every grid's points with SG++'s surpluses, and
# adaptive-hard-points.csv SG++'s values at the hard points.
with open(os.path.join(HERE, "adaptive-points.csv"), "w") as points, open(
    os.path.join(HERE, "adaptive-hard-points.csv"), "w"
) as hard:
    points.write("# basis,function,l0,i0,l1,i1,l2,i2,SG++ surplus (pysgpp 3.3.1, scripts/sgpp-fixtures.py)\n")
    hard.write("# basis,function,x,y,z,SG++ value\n")
    for basis in ("linear", "linearBoundary", "modlinear"):
        for name, g in GENZ.items():
            grid, alpha = refined(g, basis)
            if name == "genz_continuous":
                with open(os.path.join(HERE, "adaptive-%s.grid" % basis), "w") as out:
                    out.write(grid.serialize())
                with open(os.path.join(HERE, "adaptive-%s.alpha" % basis), "w") as out:
                    out.write(alpha.toString())
            storage = grid.getStorage()
            for i in range(grid.getSize()):
                p = storage.getPoint(i)
                li = " ".join("%d,%d" % (p.getLevel(d), p.getIndex(d)) for d in range(3)).replace(" ", ",")
                points.write("%s,%s,%s,%r\n" % (basis, name, li, alpha[i]))
            op = pysgpp.createOperationEval(grid)
            for x in HARD:
                hard.write("%s,%s,%r,%r,%r,%r\n" % (basis, name, x[0], x[1], x[2], op.eval(alpha, pysgpp.DataVector(list(x)))))
