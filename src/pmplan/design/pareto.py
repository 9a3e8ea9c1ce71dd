"""Pareto fronts of a study's table: the non-dominated designs."""

from __future__ import annotations

import numpy as np

__all__ = ["non_dominated"]


def non_dominated(values: np.ndarray, maximize: np.ndarray) -> np.ndarray:
    """(n,) bool: rows of ``values`` (n, m) that no other row dominates.

    maximize (m,) bool: which columns are maximized (the others minimized). Row a
    dominates row b if it is no worse in every column and better in one. Rows with a
    NaN are never on the front. O(n^2 m), fine for tens of thousands of designs.
    """
    v = np.where(np.asarray(maximize, bool), -values, values)  # all minimized
    finite = np.all(np.isfinite(v), axis=1)
    front = finite.copy()
    idx = np.flatnonzero(finite)
    for i in idx:
        if not front[i]:
            continue
        others = v[idx]
        dominated_by = np.all(others <= v[i], axis=1) & np.any(others < v[i], axis=1)
        if np.any(dominated_by):
            front[i] = False
    return front
