"""Makes the d-dimensional SG++ fixtures of sparse-grid/tests/fixtures/nd with
SG++ itself (pysgpp 3.3.1), the oracle for `sgpp::import_nd`, `NdGrid`'s
evaluation, its reductions to 3D and its integral:

  python3 -m venv target/sgpp && target/sgpp/bin/pip install pysgpp==3.3.1 "numpy<2"
  target/sgpp/bin/python scripts/sgpp-nd-fixtures.py
  target/sgpp/bin/python scripts/sgpp-nd-fixtures.py EXPORTED.grid EXPORTED.alpha POINTS.csv
  SGPP_ND_EXPORT=DIR cargo test --release -p sparse-grid --test sgpp_nd -- --ignored export_for_sgpp
  target/sgpp/bin/python scripts/sgpp-nd-fixtures.py --check DIR

For d = 4, 6 and 10 and the bases linear, linearBoundary and modlinear, from
the functions `genz_gaussian` (smooth) and `genz_discontinuous` (the
definitions of sparse_grid::nd::functions, repeated below):

- a regular grid, `dD-BASIS-regular.grid` with `dD-BASIS-regular-FUNCTION.alpha`
  (one grid text, the points being the same for both functions);
- an adaptive grid, SG++'s SurplusRefinementFunctor a few rounds from a
  regular start, `dD-BASIS-adaptive-FUNCTION.grid` / `.alpha`;
- `dD-evals.csv`: SG++'s OperationEval values at random and hard points
  (0, 1, corners, 1/2, the next float after 1/2, 1 - 2^-20, the dyadic
  planes of the grid's finest level);
- `dD-slices.csv`: SG++'s values at completed points of slices whose volume
  axes are (d-1, 1, 0), the other axes fixed at 0 and 1, at dyadic planes,
  or at random values;
- `dD-quadrature.csv`: SG++'s OperationQuadrature of each grid (the
  integral that the all-but-three marginal must keep).

linearBoundary in 10D is not stored as a grid: its smallest regular grid,
level 1, has 3^10 = 59049 points (3 MB of text). Its rows name the grid
`sampled-linearBoundary-l1`: the test builds that grid itself from the same
function (NdGrid::regular(...).sample), so SG++'s values still check our
points, hierarchization and evaluation. Its adaptive grids (refined from
that level-1 grid; the Gaussian's reach 761076 points, as refining a point
whose other coordinates are 1/2 brings all 3^9 combinations of their
ancestors) are not stored either: their rows name the grid
`sampled-linearBoundary-adaptive-l1`, and
`d10-linearBoundary-adaptive-FUNCTION.added` holds, one per line as
"level index" per dimension, the points SG++'s refinement added that are no
other point's hierarchical parent. The grid is the level-1 grid, these
points and their ancestors (checked here to be exactly SG++'s points; the
test checks that it has SG++'s point count), sampled from the function.

Given a grid and coefficients exported by sparsecast and a CSV of points (one
point per line, comma-separated), it instead loads them in SG++ and prints
its value at each point, one per line. With --check DIR it does that for
every STEM.grid/.alpha/.csv that the ignored Rust test `export_for_sgpp`
wrote to DIR and compares with our values there (STEM.ours), printing the
worst difference relative to max(1, max |value|); it fails above 1e-12.
"""
import math
import os
import random
import sys

import pysgpp
from sgpp_grids import CREATE, GENZ_ND, U, hierarchized, refined

FUNCTIONS = GENZ_ND

HERE = os.path.join(os.path.dirname(__file__), "..", "sparse-grid", "tests", "fixtures", "nd")

# Regular levels: at most a few thousand points each, to keep the fixtures small.
REGULAR = {
    4: {"linear": 5, "linearBoundary": 3, "modlinear": 5},
    6: {"linear": 4, "linearBoundary": 2, "modlinear": 4},
    10: {"linear": 4, "linearBoundary": 1, "modlinear": 4},
}
# Adaptive grids: (start level, rounds, points refined per round).
ADAPTIVE = {
    4: {"linear": (3, 6, 8), "linearBoundary": (2, 4, 6), "modlinear": (3, 6, 8)},
    6: {"linear": (3, 4, 6), "linearBoundary": (1, 2, 3), "modlinear": (3, 4, 6)},
    10: {"linear": (3, 3, 4), "modlinear": (3, 3, 4), "linearBoundary": (1, 2, 2)},
}
# Grids of more points are not stored as SG++ grid text (see above).
STORED = 20000
NEXT = math.nextafter(0.5, 1.0)


def evaluate(grid, alpha, points):
    op = pysgpp.createOperationEval(grid)
    return [op.eval(alpha, pysgpp.DataVector(list(p))) for p in points]


def exported(grid_path, alpha_path, points_path):
    """SG++'s values of a grid that sparsecast exported, at the points of a CSV."""
    grid = pysgpp.Grid.unserialize(open(grid_path).read())
    # pysgpp has no DataVector parser; the text is plain scientific notation.
    text = open(alpha_path).read().strip()
    alpha = pysgpp.DataVector([float(t) for t in text[1:-1].split(",")])
    points = [tuple(map(float, line.split(","))) for line in open(points_path) if line.strip()]
    return evaluate(grid, alpha, points)


if len(sys.argv) == 4:
    for v in exported(*sys.argv[1:]):
        print(repr(v))
    sys.exit(0)
if len(sys.argv) == 3 and sys.argv[1] == "--check":
    worst, count, stems = 0.0, 0, sorted(p[:-5] for p in os.listdir(sys.argv[2]) if p.endswith(".grid"))
    for stem in (os.path.join(sys.argv[2], s) for s in stems):
        theirs = exported(stem + ".grid", stem + ".alpha", stem + ".csv")
        ours = [float(line) for line in open(stem + ".ours")]
        assert len(ours) == len(theirs), stem
        scale = max([1.0] + [abs(v) for v in theirs])
        worst = max([worst] + [abs(a - b) / scale for a, b in zip(ours, theirs)])
        count += len(ours)
    print("SG++ read %d exported grids; %d values, worst difference %.2e" % (len(stems), count, worst))
    sys.exit(0 if worst <= 1e-12 else 1)


def finest(grid):
    storage = grid.getStorage()
    return max(storage.getPoint(i).getLevel(d) for i in range(grid.getSize()) for d in range(grid.getStorage().getDimension()))


def hard_points(d, level, rng):
    """Corners, the centre, the next float after 1/2, 1 - 2^-20, and points
    on the dyadic planes of `level` (odd multiples of 2^-level)."""
    dyadic = lambda: (2 * rng.randrange(1 << (level - 1)) + 1) / 2.0**level
    points = [
        [0.0] * d, [1.0] * d, [0.5] * d, [NEXT] * d, [1 - 2.0**-20] * d,
        [float(j % 2) for j in range(d)], [float((j + 1) % 2) for j in range(d)],
        [dyadic() for _ in range(d)], [dyadic() for _ in range(d)],
        [U[j % 3] for j in range(d)],
        [[0.0, 1.0, 0.5, NEXT, 1 - 2.0**-20][j % 5] for j in range(d)],
        [dyadic() if j % 2 else rng.random() for j in range(d)],
    ]
    return points + [[rng.random() for _ in range(d)] for _ in range(16)]


def slices(d, level, rng):
    """Completed points of slices with volume axes (d-1, 1, 0): per slice,
    the values of the other axes, then volume points at hard and random
    coordinates. Yields (slice number, point)."""
    others = [k for k in range(d) if k not in (d - 1, 1, 0)]
    dyadic = lambda: (2 * rng.randrange(1 << (level - 1)) + 1) / 2.0**level
    fixed = [
        [float(n % 2) for n in range(len(others))],
        [0.5 if n % 2 else dyadic() for n in range(len(others))],
        [rng.random() for _ in others],
    ]
    volume = [(0.0, 0.0, 0.0), (1.0, 1.0, 1.0), (0.5, NEXT, 1 - 2.0**-20), (dyadic(), dyadic(), dyadic())]
    volume += [(rng.random(), rng.random(), rng.random()) for _ in range(6)]
    for s, values in enumerate(fixed):
        for y in volume:
            x = [0.0] * d
            for k, v in zip(others, values):
                x[k] = v
            x[d - 1], x[1], x[0] = y
            yield s, x


def write(path, text):
    with open(os.path.join(HERE, path), "w") as out:
        out.write(text)


def grids(d):
    """(name, function name, grid, alpha, stored): every grid of dimension d."""
    for basis, level in REGULAR[d].items():
        stored = grid_points(d, basis, level) <= STORED
        name = "d%d-%s-regular" % (d, basis) if stored else "sampled-%s-l%d" % (basis, level)
        for fname, f in FUNCTIONS.items():
            grid, alpha = hierarchized(level, f, basis, d)
            if stored:
                write(name + ".grid", grid.serialize())
                write("%s-%s.alpha" % (name, fname), alpha.toString())
            yield name, fname, grid, alpha
    for basis, (start, steps, per_step) in ADAPTIVE[d].items():
        for fname, f in FUNCTIONS.items():
            grid, alpha = refined(f, basis, start, steps, per_step, d)
            name = "d%d-%s-adaptive-%s" % (d, basis, fname)
            if grid_points(d, basis, start) > STORED:
                write(name + ".added", added(grid, basis, fname, start, d, (start, steps, per_step)))
                yield "sampled-%s-adaptive-l%d" % (basis, start), fname, grid, alpha
                continue
            write(name + ".grid", grid.serialize())
            write(name + ".alpha", alpha.toString())
            yield name, fname, grid, alpha


def parents(point, d):
    """The hierarchical parents of a point ((level, index) per dimension)
    with boundary points: per dimension, level 1's are the two level-0
    points, level l >= 2's the neighbour one level up."""
    for j, (l, i) in enumerate(point):
        if l == 1:
            up = [(0, 0), (0, 1)]
        elif l >= 2:
            half = (i - 1) // 2
            up = [(l - 1, half if half % 2 else half + 1)]
        else:
            up = []
        for p in up:
            yield point[:j] + (p,) + point[j + 1:]


def added(grid, basis, fname, start, d, rounds):
    """The text of the points SG++'s refinement added to the regular
    level-`start` grid that are no other point's parent, one per line, after
    checking that these, their ancestors and the start grid are exactly the
    grid's points."""
    storage = grid.getStorage()
    points = set()
    for k in range(grid.getSize()):
        p = storage.getPoint(k)
        points.add(tuple((p.getLevel(j), p.getIndex(j)) for j in range(d)))
    assert len(points) == grid.getSize()
    begin = CREATE[basis](d)
    begin.getGenerator().regular(start)
    storage = begin.getStorage()
    regular = set()
    for k in range(begin.getSize()):
        p = storage.getPoint(k)
        regular.add(tuple((p.getLevel(j), p.getIndex(j)) for j in range(d)))
    assert regular <= points
    new = points - regular
    finest = new - {q for p in new for q in parents(p, d)}
    closure, todo = set(regular), list(finest)
    while todo:
        p = todo.pop()
        if p not in closure:
            closure.add(p)
            todo.extend(parents(p, d))
    assert closure == points, (len(closure), len(points))
    lines = [" ".join("%d %d" % li for li in p) + "\n" for p in sorted(finest)]
    head = (
        "# %s of %s, %dD, regular level %d refined by SurplusRefinementFunctor (start, rounds, per round) = %r:\n"
        "# %d points; the %d added points that are no other point's parent, per dimension level index\n"
        "# (pysgpp 3.3.1, scripts/sgpp-nd-fixtures.py)\n"
    ) % (fname, basis, d, start, rounds, len(points), len(finest))
    return head + "".join(lines)


def grid_points(d, basis, level):
    grid = CREATE[basis](d)
    grid.getGenerator().regular(level)
    return grid.getSize()


os.makedirs(HERE, exist_ok=True)
for d in (4, 6, 10):
    rng = random.Random(20 + d)
    coords = ",".join("x%d" % j for j in range(d))
    header = "# %s (pysgpp 3.3.1, scripts/sgpp-nd-fixtures.py)\n"
    evals = [header % ("grid,function,%s,SG++ OperationEval" % coords)]
    cuts = [header % ("grid,function,slice,%s,SG++ OperationEval (volume axes d-1, 1, 0)" % coords)]
    quadrature = [header % "grid,function,points,SG++ OperationQuadrature"]
    for name, fname, grid, alpha in grids(d):
        level = finest(grid)
        points = hard_points(d, level, rng)
        for x, v in zip(points, evaluate(grid, alpha, points)):
            evals.append("%s,%s,%s,%r\n" % (name, fname, ",".join(map(repr, x)), v))
        cut = list(slices(d, level, rng))
        for (s, x), v in zip(cut, evaluate(grid, alpha, [x for _, x in cut])):
            cuts.append("%s,%s,%d,%s,%r\n" % (name, fname, s, ",".join(map(repr, x)), v))
        q = pysgpp.createOperationQuadrature(grid).doQuadrature(alpha)
        quadrature.append("%s,%s,%d,%r\n" % (name, fname, grid.getSize(), q))
    write("d%d-evals.csv" % d, "".join(evals))
    write("d%d-slices.csv" % d, "".join(cuts))
    write("d%d-quadrature.csv" % d, "".join(quadrature))
