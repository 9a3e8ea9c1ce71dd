"""Trajectories in eta = (z, theta, phi): the paper's quintic (49), sampling, CSV files.

A ``Trajectory`` holds samples t (n,) [s], eta (n, 3) [m, rad, rad], eta_d (n, 3)
[m/s, rad/s], eta_dd (n, 3) [m/s^2, rad/s^2]. CSV files use the columns of
``pmplan solve``: t, z, theta, phi, z_d, theta_d, phi_d, z_dd, theta_dd, phi_dd,
then any others (x, y, q1.., f1.., ...), all in SI units.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import ConfigError

ETA_COLUMNS = ("z", "theta", "phi")
STATE_COLUMNS = (
    ("t",)
    + ETA_COLUMNS
    + tuple(c + "_d" for c in ETA_COLUMNS)
    + tuple(c + "_dd" for c in ETA_COLUMNS)
)

#: The paper's trajectory (49): start and end poses [m, rad, rad] and duration [s].
PAPER_START = np.array([0.020, -math.radians(10.0), -math.radians(10.0)])
PAPER_END = np.array([0.080, math.radians(10.0), math.radians(10.0)])
PAPER_DURATION = 0.5


@dataclass
class Trajectory:
    """Samples of a motion. extra: further columns by name, (n,) each, SI units."""

    t: np.ndarray
    eta: np.ndarray
    eta_d: np.ndarray
    eta_dd: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """t[-1] - t[0] [s]."""
        return float(self.t[-1] - self.t[0])

    def columns(self) -> dict[str, np.ndarray]:
        """All columns by name, state columns first."""
        cols = {"t": self.t}
        for k, suffix in ((self.eta, ""), (self.eta_d, "_d"), (self.eta_dd, "_dd")):
            for i, name in enumerate(ETA_COLUMNS):
                cols[name + suffix] = k[:, i]
        cols.update(self.extra)
        return cols


def motion_columns(P, q, q_d, f) -> dict[str, np.ndarray]:
    """The columns after the state in trajectory.csv: x, y [m] (from P_m (n, 3)),
    q1..q3 [m], q1_d..q3_d [m/s], f1..f3 [N] (each (n, 3) in)."""
    cols = {"x": np.asarray(P)[:, 0], "y": np.asarray(P)[:, 1]}
    for prefix, values in (("q{}", q), ("q{}_d", q_d), ("f{}", f)):
        for i in range(3):
            cols[prefix.format(i + 1)] = np.asarray(values)[:, i]
    return cols


def quintic_profile(s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """b(s) = 6 s^5 - 15 s^4 + 10 s^3 and its first two derivatives in s."""
    b = s**3 * (10 - 15 * s + 6 * s**2)
    b1 = 30 * s**2 * (1 - s) ** 2
    b2 = 60 * s * (1 - s) * (1 - 2 * s)
    return b, b1, b2


def quintic(t, start, end, duration: float) -> Trajectory:
    """Rest-to-rest quintic from start to end (3,) [m, rad, rad] over duration [s].

    t: sample times (n,) [s] within [0, duration].
    """
    t = np.asarray(t, dtype=float)
    s = t / duration
    b, b1, b2 = quintic_profile(s)
    delta = np.asarray(end, float) - np.asarray(start, float)
    return Trajectory(
        t=t,
        eta=np.asarray(start, float) + b[:, None] * delta,
        eta_d=(b1 / duration)[:, None] * delta,
        eta_dd=(b2 / duration**2)[:, None] * delta,
    )


def paper_trajectory(n: int = 501, duration: float = PAPER_DURATION) -> Trajectory:
    """The paper's test trajectory (49), n samples over [0, duration] [s]."""
    return quintic(np.linspace(0.0, duration, n), PAPER_START, PAPER_END, duration)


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
