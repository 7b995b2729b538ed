"""What scripts/sgpp-fixtures.py and scripts/bench_sgpp.py share: the Genz
functions as sparse_grid::analytic defines them, and SG++ regular `linear`
grids hierarchized from a function."""
import math

import pysgpp

# a = 5, u = (0.55, 0.45, 0.5), as in sparse_grid::analytic.
A, U = 5.0, (0.55, 0.45, 0.5)
GENZ = {
    "genz_gaussian": lambda x: math.exp(-A * A * sum((x[i] - U[i]) ** 2 for i in range(3))),
    "genz_continuous": lambda x: math.exp(-A * sum(abs(x[i] - U[i]) for i in range(3))),
    "genz_discontinuous": lambda x: 0.0 if x[0] > U[0] or x[1] > U[1] else math.exp(A * sum(x) / 3.0),
}


def sampled(level, f):
    """The regular level-`level` `linear` grid and f's values at its points."""
    grid = pysgpp.Grid.createLinearGrid(3)
    grid.getGenerator().regular(level)
    storage = grid.getStorage()
    alpha = pysgpp.DataVector(grid.getSize())
    for i in range(grid.getSize()):
        point = storage.getPoint(i)
        alpha[i] = f([storage.getCoordinate(point, d) for d in range(3)])
    return grid, alpha


def hierarchized(level, f):
    """As `sampled`, with the values hierarchized into surpluses."""
    grid, alpha = sampled(level, f)
    pysgpp.createOperationHierarchisation(grid).doHierarchisation(alpha)
    return grid, alpha
