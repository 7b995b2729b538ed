"""Makes the Tasmanian fixtures of sparse-grid/tests/fixtures with Tasmanian
8.2 itself, the oracle for `sgrid import-tasmanian`:

  python3 -m venv target/tasmanian && . target/tasmanian/bin/activate
  pip install cmake scikit-build setuptools wheel numpy
  nice -n 10 pip install --no-build-isolation tasmanian==8.2   # builds, ~10 min
  # if `import Tasmanian` cannot open libtasmaniansparsegrid.so:
  (cd target/tasmanian/lib && for f in libtasmanian*.so.8.2.0; do ln -sf $f ${f%.8.2.0}; done)
  python scripts/tasmanian-fixtures.py

Writes tasmanian-*.txt (ASCII) and tasmanian-*.bin (binary) grids, as
TasmanianSparseGrid.write writes them: local polynomial grids of order 1
in 3D with one output, rules localp-zero and localp-boundary, depths 2 to
4, loaded with the values of a smooth, a kinked and a discontinuous Genz
function (sparse_grid::analytic's definitions, on the domain mapped to the
unit cube), some with a domain transform; two grids refined by
setSurplusRefinement (classic) so the point sets are not regular, one
pruned by removePointsByHierarchicalCoefficient (points lose ancestors),
and one with a refinement pending (needed points); twin-tasmanian-*: the
first three grids in the other format. Then:
tasmanian-points.csv: per grid, random points of its domain and hard ones
(grid points, face centres, corners, edges, dyadic planes, the next float
after the centre, 1 - 2^-20), with the value Tasmanian's evaluate gives
there after reading the file back; tasmanian-grids.csv: per grid its rule
and Tasmanian's numbers of loaded and needed points;
tasmanian-refuse-*.{txt,bin}: grids this import refuses (rule localp,
order 2, 2D, 2 outputs, no values, a global grid, a conformal map).
"""
import math
import os

import numpy as np
import Tasmanian

HERE = os.path.join(os.path.dirname(__file__), "..", "sparse-grid", "tests", "fixtures")

# a = 5, u = (0.55, 0.45, 0.5), as in sparse_grid::analytic (and scripts/sgpp_grids.py).
A, U = 5.0, (0.55, 0.45, 0.5)
GENZ = {
    "genz_gaussian": lambda x: math.exp(-A * A * sum((x[i] - U[i]) ** 2 for i in range(3))),
    "genz_continuous": lambda x: math.exp(-A * sum(abs(x[i] - U[i]) for i in range(3))),
    "genz_discontinuous": lambda x: 0.0 if x[0] > U[0] or x[1] > U[1] else math.exp(A * sum(x) / 3.0),
}
CANONICAL = [[-1.0, 1.0]] * 3


def unit(x, domain):
    return [(x[j] - domain[j][0]) / (domain[j][1] - domain[j][0]) for j in range(3)]


def load(grid, f, domain):
    needed = grid.getNeededPoints()
    grid.loadNeededPoints(np.array([[f(unit(x, domain))] for x in needed]))


def make(rule, depth, f, domain):
    grid = Tasmanian.makeLocalPolynomialGrid(3, 1, depth, 1, rule)
    if domain is not CANONICAL:
        grid.setDomainTransform(np.array(domain))
    load(grid, GENZ[f], domain)
    return grid


def refine(grid, f, domain, tolerance, rounds):
    for _ in range(rounds):
        grid.setSurplusRefinement(tolerance, 0, "classic")
        if grid.getNumNeeded() == 0:
            break
        load(grid, GENZ[f], domain)
    return grid


rng = np.random.default_rng(18)
NEXT = math.nextafter(0.5, 1.0)


def hard_points(grid, domain):
    """Unit-cube points, mapped to the domain."""
    us = [list(u) for u in rng.random((30, 3))]
    us += [[0.5, 0.5, 0.5], [NEXT, NEXT, NEXT], [1 - 2.0 ** -20, 0.5, 0.5], [0.55, 0.45, 0.5]]
    us += [[a, b, c] for a in (0.0, 1.0) for b in (0.0, 1.0) for c in (0.0, 1.0)]  # corners
    for j in range(3):  # face centres and edges
        for end in (0.0, 1.0):
            u = [0.5, 0.3, 0.7]
            u[j] = end
            us.append(u)
    us += [[0.0, 1.0, 0.3], [0.7, 0.0, 1.0]]
    for plane in (0.5, 0.25, 0.375, 0.0625):  # dyadic planes
        for j in range(3):
            u = list(rng.random(3))
            u[j] = plane
            us.append(u)
    points = [[domain[j][0] + u[j] * (domain[j][1] - domain[j][0]) for j in range(3)] for u in us]
    loaded = grid.getLoadedPoints()  # grid points, in the domain
    for k in np.linspace(0, len(loaded) - 1, 10).astype(int):
        points.append(list(loaded[k]))
    return points


GRIDS = []  # (name, grid, domain)
GRIDS.append(("tasmanian-zero-d3.txt", make("localp-zero", 3, "genz_gaussian", CANONICAL), CANONICAL))
STRETCHED = [[-2.0, 3.0], [0.0, 1.0], [10.0, 10.5]]
GRIDS.append(("tasmanian-zero-d4.bin", make("localp-zero", 4, "genz_continuous", STRETCHED), STRETCHED))
GRIDS.append(("tasmanian-boundary-d3.bin", make("localp-boundary", 3, "genz_discontinuous", CANONICAL), CANONICAL))
SHIFTED = [[0.0, 1.0], [-1.0, 2.0], [-0.5, 0.25]]
GRIDS.append(("tasmanian-boundary-d2.txt", make("localp-boundary", 2, "genz_gaussian", SHIFTED), SHIFTED))
GRIDS.append(("tasmanian-boundary-d4.txt", make("localp-boundary", 4, "genz_continuous", CANONICAL), CANONICAL))
GRIDS.append(
    (
        "tasmanian-adaptive-zero.bin",
        refine(make("localp-zero", 2, "genz_continuous", STRETCHED), "genz_continuous", STRETCHED, 1e-2, 4),
        STRETCHED,
    )
)
GRIDS.append(
    (
        "tasmanian-adaptive-boundary.txt",
        refine(make("localp-boundary", 2, "genz_discontinuous", CANONICAL), "genz_discontinuous", CANONICAL, 5e-2, 4),
        CANONICAL,
    )
)
pruned = make("localp-zero", 4, "genz_continuous", CANONICAL)
pruned.removePointsByHierarchicalCoefficient(3e-3)
GRIDS.append(("tasmanian-pruned-zero.bin", pruned, CANONICAL))
pending = make("localp-boundary", 2, "genz_continuous", CANONICAL)
pending.setSurplusRefinement(1e-2, 0, "classic")
GRIDS.append(("tasmanian-pending.txt", pending, CANONICAL))

with open(os.path.join(HERE, "tasmanian-points.csv"), "w") as csv, open(
    os.path.join(HERE, "tasmanian-grids.csv"), "w"
) as table:
    csv.write("# file,x,y,z,Tasmanian evaluate (Tasmanian 8.2, scripts/tasmanian-fixtures.py)\n")
    table.write("# file,rule,loaded points,needed points (Tasmanian 8.2)\n")
    for name, grid, domain in GRIDS:
        path = os.path.join(HERE, name)
        grid.write(path, bUseBinaryFormat=name.endswith(".bin"))
        back = Tasmanian.TasmanianSparseGrid()
        back.read(path)  # the oracle evaluates exactly what the file holds
        points = hard_points(back, domain)
        values = back.evaluateBatch(np.array(points))
        for x, v in zip(points, values):
            csv.write("%s,%r,%r,%r,%r\n" % (name, float(x[0]), float(x[1]), float(x[2]), float(v[0])))
        table.write("%s,%s,%d,%d\n" % (name, back.getRule(), back.getNumLoaded(), back.getNumNeeded()))
        print(name, back.getRule(), back.getNumLoaded(), "loaded", back.getNumNeeded(), "needed", os.path.getsize(path), "bytes")


# The same grids in the other format: the two must import alike.
for name, grid, domain in GRIDS[:3]:
    twin = name[:-4] + (".txt" if name.endswith(".bin") else ".bin")
    grid.write(os.path.join(HERE, "twin-" + twin), bUseBinaryFormat=twin.endswith(".bin"))


def write(name, grid):
    grid.write(os.path.join(HERE, name), bUseBinaryFormat=name.endswith(".bin"))


def loaded(grid):
    needed = grid.getNeededPoints()
    grid.loadNeededPoints(np.array([[sum(x)] * grid.getNumOutputs() for x in needed]))
    return grid


write("tasmanian-refuse-localp.txt", loaded(Tasmanian.makeLocalPolynomialGrid(3, 1, 1, 1, "localp")))
write("tasmanian-refuse-order2.bin", loaded(Tasmanian.makeLocalPolynomialGrid(3, 1, 1, 2, "localp-zero")))
write("tasmanian-refuse-2d.bin", loaded(Tasmanian.makeLocalPolynomialGrid(2, 1, 1, 1, "localp-zero")))
write("tasmanian-refuse-outputs2.txt", loaded(Tasmanian.makeLocalPolynomialGrid(3, 2, 1, 1, "localp-zero")))
write("tasmanian-refuse-novalues.bin", Tasmanian.makeLocalPolynomialGrid(3, 1, 1, 1, "localp-zero"))
write("tasmanian-refuse-global.txt", loaded(Tasmanian.makeGlobalGrid(3, 1, 1, "level", "clenshaw-curtis")))
conformal = loaded(Tasmanian.makeLocalPolynomialGrid(3, 1, 1, 1, "localp-boundary"))
conformal.setConformalTransformASIN(np.array([2, 2, 2]))
write("tasmanian-refuse-conformal.bin", conformal)
