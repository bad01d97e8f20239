"""grid.png: one heatmap per metric, robots x products (matplotlib, Agg backend)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

try:
    import matplotlib
except ModuleNotFoundError as missing:  # the benchmarks' extra is not installed
    raise SystemExit("actflex bench needs matplotlib for its plots: "
                     "pip install 'actflex[bench]'") from missing

matplotlib.use("Agg")  # files only; never a display

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from app.bench.rows import METRICS  # noqa: E402
from app.bench.tables import TITLES, cell_means  # noqa: E402


def plot_grid(rows: list[dict[str, Any]], path: Path) -> None:
    """Write the three heatmaps side by side, each cell annotated with its mean."""
    robots = list(dict.fromkeys(r["robot"] for r in rows))
    products = list(dict.fromkeys(r["product"] for r in rows))
    fig, axes = plt.subplots(1, len(METRICS), figsize=(4.2 * len(METRICS),
                                                       1.2 + 0.6 * len(robots)),
                             constrained_layout=True)
    image = None
    for ax, metric in zip(np.atleast_1d(axes), METRICS, strict=True):
        means = cell_means(rows, metric)
        grid = np.array([[means.get((r, p), np.nan) for p in products] for r in robots])
        image = ax.imshow(grid, vmin=0.0, vmax=1.0, cmap="viridis", aspect="auto")
        ax.set_xticks(range(len(products)), products)
        ax.set_yticks(range(len(robots)), robots)
        ax.set_title(TITLES[metric], fontsize=10)
        for i in range(len(robots)):
            for j in range(len(products)):
                if not np.isnan(grid[i, j]):
                    ax.text(j, i, f"{grid[i, j]:.2f}", ha="center", va="center",
                            color="black" if grid[i, j] > 0.6 else "white", fontsize=9)
    if image is not None:
        fig.colorbar(image, ax=axes, shrink=0.8, label="mean Eq. 2 score")
    fig.savefig(path, dpi=110)
    plt.close(fig)
