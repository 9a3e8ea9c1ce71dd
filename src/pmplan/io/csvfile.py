"""Trajectory CSV files: a header row of column names, then one row per sample, SI units.

The state columns come first (``pmplan.motion.trajectory.STATE_COLUMNS``): t [s],
z, theta, phi [m, rad, rad], their _d and _dd; then any others (x, y [m], q1.. [m],
f1.. [N], ...).
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from pmplan.errors import ConfigError
from pmplan.motion.trajectory import ETA_COLUMNS, STATE_COLUMNS, Trajectory

__all__ = ["read_csv", "read_trajectory", "write_csv"]


def write_csv(path: str | Path, columns: dict[str, np.ndarray]) -> None:
    """Write equal-length columns to a CSV file with a header row."""
    names = list(columns)
    data = np.column_stack([np.asarray(columns[n], float) for n in names])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        for row in data:
            w.writerow([repr(float(v)) for v in row])


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """Read a CSV file of numbers with a header row: columns by name."""
    path = Path(path)
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise ConfigError(path, "<file>", str(path), "no such trajectory file") from None
    if len(rows) < 3:
        raise ConfigError(path, "<rows>", len(rows) - 1, "a trajectory needs at least 2 rows")
    header = [h.strip() for h in rows[0]]
    try:
        data = np.array([[float(v) for v in r] for r in rows[1:] if r], dtype=float)
    except ValueError as exc:
        raise ConfigError(path, "<data>", str(exc), "every value must be a number") from None
    if data.shape[1] != len(header):
        raise ConfigError(path, "<header>", header, "rows and header differ in length")
    return {h: data[:, i] for i, h in enumerate(header)}


def read_trajectory(path: str | Path) -> Trajectory:
    """A Trajectory from a CSV with at least the columns t, z, theta, phi.

    Missing derivative columns are formed by finite differences (np.gradient).
    """
    cols = read_csv(path)
    for name in ("t",) + ETA_COLUMNS:
        if name not in cols:
            raise ConfigError(path, name, None, "missing column")
    t = cols["t"]
    if not np.all(np.diff(t) > 0):
        raise ConfigError(path, "t", "not increasing", "times must increase strictly")
    eta = np.column_stack([cols[c] for c in ETA_COLUMNS])

    def deriv(suffix: str, base: np.ndarray) -> np.ndarray:
        names = [c + suffix for c in ETA_COLUMNS]
        if all(n in cols for n in names):
            return np.column_stack([cols[n] for n in names])
        return np.gradient(base, t, axis=0)

    eta_d = deriv("_d", eta)
    eta_dd = deriv("_dd", eta_d)
    extra = {k: v for k, v in cols.items() if k not in STATE_COLUMNS}
    return Trajectory(t=t, eta=eta, eta_d=eta_d, eta_dd=eta_dd, extra=extra)
