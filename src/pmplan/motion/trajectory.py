"""Trajectories in eta = (z, theta, phi): the samples of a motion, the paper's quintic (49).

A ``Trajectory`` holds samples t (n,) [s], eta (n, 3) [m, rad, rad], eta_d (n, 3)
[m/s, rad/s], eta_dd (n, 3) [m/s^2, rad/s^2]. CSV files (``pmplan.io.csvfile``) use the
columns of ``pmplan solve``: t, z, theta, phi, z_d, theta_d, phi_d, z_dd, theta_dd,
phi_dd, then any others (x, y, q1.., f1.., ...), all in SI units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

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


def motion_columns(
    P: ArrayLike, q: ArrayLike, q_d: ArrayLike, f: ArrayLike
) -> dict[str, np.ndarray]:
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


def quintic(t: ArrayLike, start: ArrayLike, end: ArrayLike, duration: float) -> Trajectory:
    """Rest-to-rest quintic from start to end (3,) [m, rad, rad] over duration [s].

    t: sample times (n,) [s] within [0, duration].
    """
    t_arr = np.asarray(t, dtype=float)
    s = t_arr / duration
    b, b1, b2 = quintic_profile(s)
    delta = np.asarray(end, float) - np.asarray(start, float)
    return Trajectory(
        t=t_arr,
        eta=np.asarray(start, float) + b[:, None] * delta,
        eta_d=(b1 / duration)[:, None] * delta,
        eta_dd=(b2 / duration**2)[:, None] * delta,
    )


def paper_trajectory(n: int = 501, duration: float = PAPER_DURATION) -> Trajectory:
    """The paper's test trajectory (49), n samples over [0, duration] [s]."""
    return quintic(np.linspace(0.0, duration, n), PAPER_START, PAPER_END, duration)
