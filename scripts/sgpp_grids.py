"""What scripts/sgpp-fixtures.py, scripts/sgpp-nd-fixtures.py and
scripts/bench_sgpp*.py share: the Genz functions as sparse_grid::analytic
(3D) and sparse_grid::nd::functions (any dimension) define them, and SG++
regular grids (linear, linearBoundary, modlinear) in any dimension,
hierarchized from a function or refined from one."""
import math

import pysgpp

# a = 5, u = (0.55, 0.45, 0.5), as in sparse_grid::analytic.
A, U = 5.0, (0.55, 0.45, 0.5)
GENZ = {
    "genz_gaussian": lambda x: math.exp(-A * A * sum((x[i] - U[i]) ** 2 for i in range(3))),
    "genz_continuous": lambda x: math.exp(-A * sum(abs(x[i] - U[i]) for i in range(3))),
    "genz_discontinuous": lambda x: 0.0 if x[0] > U[0] or x[1] > U[1] else math.exp(A * sum(x) / 3.0),
}


# The same in any dimension, u_j = U[j % 3], as in sparse_grid::nd::functions.
def genz_gaussian_nd(x):
    r2 = 0.0
    for j, xj in enumerate(x):
        r2 += (xj - U[j % 3]) * (xj - U[j % 3])
    return math.exp(-A * A * r2)


def genz_discontinuous_nd(x):
    if x[0] > U[0] or x[1] > U[1]:
        return 0.0
    return math.exp(A * sum(x) / len(x))


GENZ_ND = {"genz_gaussian": genz_gaussian_nd, "genz_discontinuous": genz_discontinuous_nd}


CREATE = {
    "linear": pysgpp.Grid.createLinearGrid,
    "linearBoundary": pysgpp.Grid.createLinearBoundaryGrid,
    "modlinear": pysgpp.Grid.createModLinearGrid,
}


def values(grid, f):
    """f at the points of `grid`, in its storage order."""
    storage = grid.getStorage()
    dim = grid.getStorage().getDimension()
    alpha = pysgpp.DataVector(grid.getSize())
    for i in range(grid.getSize()):
        point = storage.getPoint(i)
        alpha[i] = f([storage.getCoordinate(point, d) for d in range(dim)])
    return alpha


def sampled(level, f, basis="linear", dim=3):
    """The regular level-`level` grid of `basis` (an SG++ type name) in
    `dim` dimensions and f's values at its points."""
    grid = CREATE[basis](dim)
    grid.getGenerator().regular(level)
    return grid, values(grid, f)


def hierarchized(level, f, basis="linear", dim=3):
    """As `sampled`, with the values hierarchized into surpluses."""
    grid, alpha = sampled(level, f, basis, dim)
    pysgpp.createOperationHierarchisation(grid).doHierarchisation(alpha)
    return grid, alpha


def refined(f, basis, start=2, steps=12, per_step=6, dim=3):
    """SG++'s surplus refinement from the regular level-`start` grid: `steps`
    times, the `per_step` points with the largest surpluses get their
    children (and missing ancestors); the grid is re-sampled and
    hierarchized each time."""
    grid, alpha = hierarchized(start, f, basis, dim)
    for _ in range(steps):
        functor = pysgpp.SurplusRefinementFunctor(alpha, per_step)
        grid.getGenerator().refine(functor)
        alpha = values(grid, f)
        pysgpp.createOperationHierarchisation(grid).doHierarchisation(alpha)
    return grid, alpha
