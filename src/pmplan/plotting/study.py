"""Pareto plots of a design study: every pair of objectives, the front highlighted."""

from __future__ import annotations

import itertools
from typing import Any

import matplotlib.pyplot as plt
import numpy as np


def plot_pareto(
    columns: tuple[str, ...] | list[str],
    values: np.ndarray,
    ok: np.ndarray,
    front: np.ndarray,
    maximize: np.ndarray,
    title: str = "",
) -> Any:
    """One panel per pair of objectives (a strip for a single one): designs with status
    "ok" in grey, the non-dominated ones in red, failed designs left out.

    columns (m,): the objectives' column names (units in their suffixes); values (n, m):
    every design's objectives (SI units, as in the table); ok, front (n,) bool;
    maximize (m,) bool (marked "max" / "min" on the axes).
    """
    m = len(columns)
    pairs = list(itertools.combinations(range(m), 2)) or [(0, 0)]
    ncol = min(3, len(pairs))
    nrow = int(np.ceil(len(pairs) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.6 * nrow), squeeze=False)
    sense = ["max" if mx else "min" for mx in maximize]
    rest = ok & ~front
    for ax, (i, j) in zip(axes.flat, pairs, strict=False):
        if i == j:
            ax.plot(values[rest, i], np.zeros(rest.sum()), "o", color="0.7", ms=4, label="design")
            ax.plot(values[front, i], np.zeros(front.sum()), "o", color="C3", ms=6, label="front")
            ax.set_yticks([])
        else:
            ax.plot(values[rest, i], values[rest, j], "o", color="0.7", ms=4, label="design")
            ax.plot(values[front, i], values[front, j], "o", color="C3", ms=6, label="front")
            ax.set_ylabel(f"{columns[j]} ({sense[j]})")
        ax.set_xlabel(f"{columns[i]} ({sense[i]})")
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(pairs) :]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=8)
    n_fail = int(np.sum(~ok))
    fig.suptitle(
        f"{title}: {int(ok.sum())} designs ok, {n_fail} failed, {int(front.sum())} non-dominated"
    )
    return fig
