"""Fixed-rate setpoints of a solved motion for a controller, in CSV or JSON.

    table = setpoints(pmplan.load_result("results/paper_min_force"), rate=1000.0)
    write_setpoints("setpoints.csv", table)

Samples t_k = k / rate [s], k = 0 .. floor(T rate) (the last at or before T), evaluated
exactly from the collocation polynomials (``pmplan.control.solution``). Columns: those of
trajectory.csv (t, z, theta, phi, their _d and _dd, x, y, q1..q3, q1_d..q3_d, f1..f3)
plus q1_dd..q3_dd [m/s^2]; f is the feedforward (the model's inverse dynamics) [N].
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pmplan.control.solution import LoadedResult
from pmplan.errors import ConfigError
from pmplan.io.csvfile import write_csv
from pmplan.io.output import atomic_output_file, json_text
from pmplan.motion.trajectory import STATE_COLUMNS

__all__ = ["SETPOINT_COLUMNS", "UNITS", "setpoints", "write_setpoints"]

#: Columns of a setpoint table, in order.
SETPOINT_COLUMNS = (
    STATE_COLUMNS
    + ("x", "y")
    + tuple(f"q{i}" for i in (1, 2, 3))
    + tuple(f"q{i}_d" for i in (1, 2, 3))
    + tuple(f"f{i}" for i in (1, 2, 3))
    + tuple(f"q{i}_dd" for i in (1, 2, 3))
)
#: Unit of each column.
UNITS = {
    "t": "s",
    "z": "m",
    "theta": "rad",
    "phi": "rad",
    "z_d": "m/s",
    "theta_d": "rad/s",
    "phi_d": "rad/s",
    "z_dd": "m/s^2",
    "theta_dd": "rad/s^2",
    "phi_dd": "rad/s^2",
    "x": "m",
    "y": "m",
    **{f"q{i}": "m" for i in (1, 2, 3)},
    **{f"q{i}_d": "m/s" for i in (1, 2, 3)},
    **{f"f{i}": "N" for i in (1, 2, 3)},
    **{f"q{i}_dd": "m/s^2" for i in (1, 2, 3)},
}


def sample_times(duration: float, rate: float) -> np.ndarray:
    """t_k = k / rate [s] for k = 0 .. floor(duration rate) (within rounding)."""
    K = int(np.floor(duration * rate * (1 + 1e-12)))
    return np.minimum(np.arange(K + 1) / rate, duration)


def setpoints(result: LoadedResult, rate: float) -> dict[str, np.ndarray]:
    """The setpoint columns (SETPOINT_COLUMNS) at rate [Hz] (ConfigError if not > 0)."""
    if not (np.isfinite(rate) and rate > 0):
        raise ConfigError("--rate", "rate", rate, "must be a positive number of Hz")
    cols = result.evaluate(sample_times(result.duration, rate)).columns()
    return {name: cols[name] for name in SETPOINT_COLUMNS}


def write_setpoints(
    path: str | Path,
    table: dict[str, np.ndarray],
    fmt: str | None = None,
    meta: dict | None = None,
    force: bool = False,
) -> None:
    """Write the table as CSV (header row, SI units) or JSON ({"units", "columns", meta}),
    by ``fmt`` or the file's suffix, atomically (pmplan.io.output.atomic_output_file): an
    existing ``path`` is an OutputExistsError unless ``force``, also when a concurrent run
    wrote it meanwhile; a failure leaves nothing behind."""
    path = Path(path)
    fmt = fmt or path.suffix.lstrip(".").lower()
    if fmt not in ("csv", "json"):
        raise ConfigError(path, "--format", fmt, "expected csv or json (or a .csv/.json file)")
    with atomic_output_file(path, force) as tmp:
        if fmt == "csv":
            write_csv(tmp, table)
        else:
            doc = dict(meta or {})
            doc["units"] = {k: UNITS.get(k, "") for k in table}
            doc["columns"] = {k: np.asarray(v, float).tolist() for k, v in table.items()}
            tmp.write_text(json_text(doc, indent=1) + "\n")
