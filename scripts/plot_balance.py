"""Plot `render-node balance --csv` output: min/max rank work against the
number of render ranks, one panel per cost map, one line per selector."""
import csv
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

source, target = sys.argv[1], sys.argv[2]
series = defaultdict(lambda: ([], []))
maps, selectors = [], []
with open(source) as f:
    for row in csv.DictReader(f):
        key = (row["cost_map"], row["selector"])
        series[key][0].append(int(row["ranks"]))
        series[key][1].append(float(row["balance"]))
        if row["cost_map"] not in maps:
            maps.append(row["cost_map"])
        if row["selector"] not in selectors:
            selectors.append(row["selector"])

columns = 2
rows = (len(maps) + columns - 1) // columns
fig, grid = plt.subplots(rows, columns, figsize=(11, 3.8 * rows), sharey=True, squeeze=False)
axes = grid.flatten()
for ax, cost_map in zip(axes, maps):
    for selector in selectors:
        ranks, balance = series[(cost_map, selector)]
        style = {"linewidth": 1.8, "zorder": 3} if selector == "best" else {"linewidth": 0.7}
        ax.plot(ranks, balance, label=selector, **style)
    ax.axhline(0.98, color="grey", linestyle="--", linewidth=0.8)
    ax.set_title(f"cost map: {cost_map}")
    ax.set_xlabel("render ranks n")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
for row in grid:
    row[0].set_ylabel("min / max rank work")
axes[len(maps) - 1].legend(loc="lower left", fontsize=8)
fig.suptitle("Load balance on 512 x 512 (dashed: the 0.98 goal)")
fig.tight_layout()
fig.savefig(target, dpi=110)
print(f"wrote {target}")
