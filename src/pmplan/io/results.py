"""Result directories (what ``pmplan solve`` writes): the files, written and read back
with every entry checked. Plain arrays, dicts and files only: the typed Result is
``pmplan.planning.result`` (``pmplan.load_result``), which reads and writes through here.

A result directory holds

- trajectory.csv: the motion on the dense grid (``pmplan.io.csvfile``: t, eta's names,
  their _d and _dd, the parasitic coordinates, q, q_d, f, ...), SI units;
- summary.json: the figures of the solve (``Result.summary``) and its provenance;
- solution.npz: the collocation polynomials (tau, X, X_end, T, to_eta) and the strings
  name, compatibility, robot_sha256;
- robot.toml: the robot file the result was planned with (a copy; with co-design, the
  optimal robot), its sha256 recorded in solution.npz;
- solution.png: the plot (written by ``pmplan solve``; not read back).

A result directory can be truncated, edited, or assembled from two results. Each check
here is a one-line ConfigError naming the file, the key and the value:

- solution.npz: a readable .npz; the keys tau (d+1,) [-] (0 first, strictly increasing,
  in [0, 1]), X (n_x, N, d+1) with n_x = 3 n (the chain state of eta (n,)) or 3 (of a
  path parameter), X_end (n_x,), T [s] (> 0), to_eta (a serialized CasADi Function
  x (n_x,) -> three (n,) outputs), all finite numbers; name, compatibility and
  robot_sha256 as strings when present (``pmplan.control.solution`` then checks n
  against the robot's mechanism);
- robot.toml: the robot the solution was planned with (its sha256 equal to the one
  solution.npz records, else to summary.json's provenance);
- trajectory.csv: the same motion as solution.npz (its eta at its times) and the same
  robot (its f1..f3 equal to the robot's inverse dynamics), within MATCH_TOL_REL;
- summary.json: strict JSON holding an object.
"""

from __future__ import annotations

import json
import shutil
import zipfile
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from pmplan.errors import ConfigError
from pmplan.io.csvfile import write_csv
from pmplan.io.provenance import file_sha256, write_summary

__all__ = [
    "MATCH_TOL_REL",
    "RESULT_FILES",
    "ROBOT_FILE",
    "SOLUTION_FILE",
    "SUMMARY_FILE",
    "TRAJECTORY_FILE",
    "check_result_files",
    "check_robot_file",
    "check_same_columns",
    "provenance_robot_sha256",
    "read_solution",
    "read_summary",
    "write_result_files",
    "write_solution_file",
]

#: The dense motion, the figures, the polynomials, the robot file (module docstring).
TRAJECTORY_FILE = "trajectory.csv"
SUMMARY_FILE = "summary.json"
SOLUTION_FILE = "solution.npz"
ROBOT_FILE = "robot.toml"
#: The files a result directory must hold to be loaded.
RESULT_FILES = (SOLUTION_FILE, ROBOT_FILE, TRAJECTORY_FILE, SUMMARY_FILE)

#: trajectory.csv against solution.npz and the robot (relative to each column's peak):
#: written from the same doubles, they agree to rounding (~1e-15); a different motion
#: or robot differs by far more.
MATCH_TOL_REL = 1e-8

_REQUIRED = ("tau", "X", "X_end", "T", "to_eta")
_STRINGS = ("name", "compatibility", "robot_sha256")


def _entries(path: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(path, allow_pickle=False) as d:
            data: dict[str, np.ndarray] = {}
            for key in d.files:
                try:
                    data[key] = d[key]
                except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
                    reason = f"corrupted entry: {exc}"
                    raise ConfigError(path, key, "<unreadable>", reason) from None
            return data
    except ConfigError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        reason = f"not a readable .npz (truncated or corrupted?): {type(exc).__name__}: {exc}"
        raise ConfigError(path, "<file>", path.name, reason) from None


def _finite_array(path: Path, data: dict[str, np.ndarray], key: str, ndim: int) -> np.ndarray:
    v = data[key]
    if v.dtype.kind not in "fiu" or v.ndim != ndim:
        raise ConfigError(
            path, key, f"{v.dtype} array of shape {v.shape}", f"expected {ndim}-D numbers"
        )
    v = v.astype(float)
    if not np.all(np.isfinite(v)):
        raise ConfigError(path, key, float(v[~np.isfinite(v)].flat[0]), "not a finite number")
    return v


def _to_eta(path: Path, data: dict[str, np.ndarray], n_x: int) -> ca.Function:
    v = data["to_eta"]
    if v.dtype.kind != "U" or v.ndim != 0:
        raise ConfigError(path, "to_eta", f"{v.dtype} {v.shape}", "expected a serialized Function")
    try:
        fn = ca.Function.deserialize(str(v))
    except RuntimeError:
        raise ConfigError(path, "to_eta", str(v)[:40], "not a serialized CasADi Function") from None
    shapes = [fn.size_out(i) for i in range(fn.n_out())]
    n = shapes[0][0] if shapes else 0
    chain = n_x in (3, 3 * n)  # x = (eta, eta_d, eta_dd) or (s, s_d, s_dd)
    if fn.n_in() != 1 or fn.size_in(0) != (n_x, 1) or shapes != [(n, 1)] * 3 or not chain:
        got = f"{fn.n_in()} input(s) {[fn.size_in(i) for i in range(fn.n_in())]} -> {shapes}"
        raise ConfigError(
            path, "to_eta", got, f"expected x ({n_x},) -> eta, eta_d, eta_dd (n,), n_x = 3 or 3 n"
        )
    return fn


def read_solution(path: Path) -> tuple[dict[str, Any], dict[str, str]]:
    """The checked entries of solution.npz (module doc): ({tau, X, X_end, T, to_eta},
    {name, compatibility, robot_sha256 as present}); ConfigError naming path and key."""
    data = _entries(path)
    for key in _REQUIRED:
        if key not in data:
            raise ConfigError(path, key, None, "missing entry (not a pmplan solution file)")
    tau = _finite_array(path, data, "tau", 1)
    if len(tau) < 2 or tau[0] != 0.0 or np.any(np.diff(tau) <= 0) or tau[-1] > 1.0:
        raise ConfigError(path, "tau", tau.tolist(), "expected 0 = tau_0 < ... <= 1")
    X = _finite_array(path, data, "X", 3)
    if X.shape[0] < 3 or X.shape[0] % 3 or X.shape[1] < 1 or X.shape[2] != len(tau):
        raise ConfigError(
            path, "X", f"shape {X.shape}", f"expected (3 n or 3, N >= 1, {len(tau)}) for tau"
        )
    X_end = _finite_array(path, data, "X_end", 1)
    if X_end.shape != (X.shape[0],):
        raise ConfigError(path, "X_end", f"shape {X_end.shape}", f"expected ({X.shape[0]},)")
    T = _finite_array(path, data, "T", 0)
    if not float(T) > 0.0:
        raise ConfigError(path, "T", float(T), "the duration must be > 0 s")
    arrays = {"tau": tau, "X": X, "X_end": X_end, "T": float(T)}
    arrays["to_eta"] = _to_eta(path, data, X.shape[0])
    extra: dict[str, str] = {}
    for key in _STRINGS:
        if key in data:
            v = data[key]
            if v.dtype.kind != "U" or v.ndim != 0:
                raise ConfigError(path, key, f"{v.dtype} {v.shape}", "expected a string")
            extra[key] = str(v)
    return arrays, extra


def read_summary(path: Path) -> dict[str, Any]:
    """summary.json as a dict (ConfigError if it is not strict JSON holding an object)."""
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise ConfigError(path, "<file>", path.name, f"not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ConfigError(path, "<file>", type(data).__name__, "expected a JSON object")
    return data


def check_robot_file(robot_file: Path, sha256: str | None, recorded: dict[str, str]) -> None:
    """ConfigError unless robot_file's sha256 equals the one solution.npz records
    (``recorded["robot_sha256"]``), or summary.json's provenance when it records none."""
    if sha256 is None:
        raise ConfigError(robot_file, "<file>", robot_file.name, "cannot be read")
    want = recorded.get("robot_sha256")
    if want is not None and want != sha256:
        raise ConfigError(
            robot_file,
            "sha256",
            sha256[:16],
            f"not the robot this result was planned with (solution.npz records {want[:16]})",
        )


def provenance_robot_sha256(summary: dict[str, Any]) -> str | None:
    """The robot file's sha256 that summary.json's provenance records, or None."""
    prov = summary.get("provenance")
    files = prov.get("input_files") if isinstance(prov, dict) else None
    entry = files.get("robot") if isinstance(files, dict) else None
    sha = entry.get("sha256") if isinstance(entry, dict) else None
    return sha if isinstance(sha, str) else None


def check_same_columns(
    source: Path, got: dict[str, np.ndarray], want: dict[str, np.ndarray], what: str
) -> None:
    """ConfigError naming source and the first column of ``got`` (read from source) that
    differs from ``want`` by more than MATCH_TOL_REL of its peak."""
    for key, w in want.items():
        if key not in got:
            continue
        w = np.asarray(w, float)
        scale = max(float(np.max(np.abs(w))), 1e-12)
        err = float(np.max(np.abs(np.asarray(got[key], float) - w))) / scale
        if not err <= MATCH_TOL_REL:
            off = f"off by {err:.3g} of its peak"
            raise ConfigError(source, key, off, f"does not match {what}")


def check_result_files(directory: Path) -> None:
    """ConfigError naming the first of RESULT_FILES that ``directory`` lacks."""
    d = Path(directory)
    for name in RESULT_FILES:
        if not (d / name).is_file():
            raise ConfigError(d / name, "<file>", str(d), "not a result directory of pmplan solve")


def write_solution_file(path: Path, arrays: dict[str, Any]) -> None:
    """solution.npz: the arrays (tau, X, X_end, T, to_eta as a serialized string) and
    strings of ``arrays``, as ``read_solution`` reads them."""
    entries: dict[str, Any] = {k: np.array(v) for k, v in arrays.items()}
    np.savez(path, **entries)


def write_result_files(
    directory: Path,
    columns: dict[str, np.ndarray],
    solution: dict[str, Any],
    summary: dict[str, Any],
    robot_file: str | Path | None,
    inputs: dict[str, str | Path | None] | None = None,
    solver: dict[str, Any] | None = None,
) -> None:
    """A result directory's files into ``directory`` (existing; e.g. the temporary one
    of ``pmplan.io.output.atomic_output_dir``): trajectory.csv (columns, SI), robot.toml
    (a copy of robot_file; None: the one already in directory), solution.npz (solution's
    entries and robot.toml's sha256), summary.json (summary with the provenance of the
    input files ``inputs`` and of ``solver``: ``pmplan.io.provenance``)."""
    d = Path(directory)
    write_csv(d / TRAJECTORY_FILE, columns)
    if robot_file is not None:
        shutil.copyfile(robot_file, d / ROBOT_FILE)
    sha = file_sha256(d / ROBOT_FILE) or ""
    write_solution_file(d / SOLUTION_FILE, {**solution, "robot_sha256": sha})
    write_summary(d / SUMMARY_FILE, summary, inputs=inputs, solver=solver)
