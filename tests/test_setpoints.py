"""Saved results evaluate exactly (the collocation polynomials) and export fixed-rate setpoints.

The independent reference is the planner's own dense grid: trajectory.csv of ``pmplan
solve`` was sampled by pmplan.planning.planner.dense_samples from the raw solution in
memory; the loaded result must give the same motion at those times.
"""

from __future__ import annotations

import json
import threading

import numpy as np
import pytest
from cli_run import leftovers, run
from solved import MIN_FORCE, PATH_TIME, solve_to

import pmplan
from pmplan.cli.app import main
from pmplan.control.setpoints import SETPOINT_COLUMNS, write_setpoints
from pmplan.errors import NonFiniteError
from pmplan.io.csvfile import read_csv
from pmplan.io.output import OutputExistsError
from pmplan.motion.trajectory import STATE_COLUMNS

#: The loaded polynomials reproduce trajectory.csv to this (relative to each column's peak).
SAME_TOL_REL = 1e-12
#: q_dd against central differences of q_d (step FD_STEP [s]), relative to its peak.
FD_STEP = 1e-5
FD_TOL_REL = 1e-6
RATE = 1000.0


@pytest.fixture(scope="module", params=["min_force", "path_time"])
def result_dir(request, tmp_path_factory):
    text = {"min_force": MIN_FORCE, "path_time": PATH_TIME}[request.param]
    return solve_to(tmp_path_factory.mktemp(request.param), text)


def _assert_columns_equal(got: dict, want: dict, names, what: str) -> None:
    for name in names:
        scale = max(float(np.max(np.abs(want[name]))), 1e-9)
        err = float(np.max(np.abs(got[name] - want[name]))) / scale
        assert err <= SAME_TOL_REL, f"{what}: column {name} differs by {err:.3g} of its peak"


def test_loaded_result_equals_the_planners_dense_grid(result_dir):
    res = pmplan.load_result(result_dir)
    csv = read_csv(result_dir / "trajectory.csv")
    got = res.evaluate(csv["t"]).columns()
    names = [c for c in csv if c in got and c != "t"]
    assert len(names) == 20, f"compared only {names}"
    _assert_columns_equal(got, csv, names, "load_result(...).evaluate vs trajectory.csv")
    assert res.duration == pytest.approx(csv["t"][-1], rel=1e-15)


def test_q_dd_is_the_derivative_of_q_d(result_dir):
    """q_dd at each setpoint is d/dt q_d along the motion through that state (central
    differences of the model's q_d along eta + s eta_d + s^2/2 eta_dd). (The polynomials of
    eta_d and eta_dd agree with each other's derivatives only at the collocation points.)"""
    res = pmplan.load_result(result_dir)
    tr = res.evaluate(np.linspace(0.05, 0.95, 37) * res.duration)
    e, ed, edd = tr.eta, tr.eta_d, tr.eta_dd
    qd = [
        res.robot.actuator_velocities(e + s * ed + 0.5 * s**2 * edd, ed + s * edd)
        for s in (FD_STEP, -FD_STEP)
    ]
    fd = (qd[0] - qd[1]) / (2 * FD_STEP)
    for i in (1, 2, 3):
        q_dd = tr.extra[f"q{i}_dd"]
        err = np.max(np.abs(fd[:, i - 1] - q_dd)) / np.max(np.abs(q_dd))
        assert err <= FD_TOL_REL, f"q{i}_dd vs finite differences of q{i}_d: {err:.3g}"


def test_export_csv_and_json_equal_the_result(result_dir, tmp_path, capsys):
    res = pmplan.load_result(result_dir)
    for fmt in ("csv", "json"):
        out = tmp_path / f"setpoints.{fmt}"
        argv = ["export", str(result_dir), "--rate", str(RATE), "--out", str(out)]
        assert main(argv) == 0, f"pmplan export --out {out.name} failed"
        if fmt == "csv":
            table = read_csv(out)
            assert tuple(table) == SETPOINT_COLUMNS, f"CSV columns {list(table)}"
        else:
            doc = json.loads(out.read_text())
            table = {k: np.asarray(v) for k, v in doc["columns"].items()}
            assert doc["units"]["q1_dd"] == "m/s^2" and doc["rate_Hz"] == RATE
        t = table["t"]
        n = int(np.floor(res.duration * RATE + 1e-9)) + 1
        assert len(t) == n, f"{fmt}: {len(t)} setpoints, expected {n}"
        np.testing.assert_allclose(
            np.diff(t), 1.0 / RATE, rtol=1e-9, err_msg=f"{fmt}: not fixed-rate"
        )
        _assert_columns_equal(table, res.evaluate(t).columns(), SETPOINT_COLUMNS[1:], fmt)
    # the trajectory.csv columns first, in the same order
    csv_cols = list(read_csv(result_dir / "trajectory.csv"))
    assert list(SETPOINT_COLUMNS[: len(STATE_COLUMNS) + 11]) == csv_cols[: len(STATE_COLUMNS) + 11]


def test_export_bad_input(result_dir, tmp_path, capsys):
    out = tmp_path / "sp.csv"
    assert main(["export", str(tmp_path), "--out", str(out)]) == 2, "not a result dir"
    assert "solution.npz" in capsys.readouterr().err
    assert main(["export", str(result_dir), "--rate", "0", "--out", str(out)]) == 2
    assert "rate" in capsys.readouterr().err
    assert main(["export", str(result_dir), "--out", str(tmp_path / "sp.txt")]) == 2
    assert not out.exists() and not (tmp_path / "sp.txt").exists(), "half-written output"
    assert not list(tmp_path.glob(".sp*")), "a temporary file was left behind"


def test_evaluate_outside_the_motion_is_an_error(result_dir):
    res = pmplan.load_result(result_dir)
    with pytest.raises(ValueError, match="must lie in"):
        res.evaluate([res.duration * 1.01])


# ---- the output file: exclusive without --force, atomic, also under concurrent runs ----


def test_export_never_replaces_an_existing_file_without_force(result_dir, tmp_path, capsys):
    out = tmp_path / "sp.csv"
    out.write_text("precious")
    r = run(["export", result_dir, "--out", out], capsys).check(bad_input=True)
    assert "exists" in r.err and "--force" in r.err, f"unexpected message: {r.err}"
    assert out.read_text() == "precious", "export without --force replaced an existing file"
    run(["export", result_dir, "--out", out, "--force"], capsys).check()
    assert tuple(read_csv(out)) == SETPOINT_COLUMNS, "export --force did not replace the file"
    d = tmp_path / "adir.csv"
    d.mkdir()
    r = run(["export", result_dir, "--out", d, "--force"], capsys).check(bad_input=True)
    assert "directory" in r.err, f"a directory as --out: {r.err}"
    assert not leftovers(tmp_path), f"left behind: {leftovers(tmp_path)}"


def test_concurrent_exports_one_winner(tmp_path):
    """Eight writers race for one file without force: exactly one wins, the others get
    OutputExistsError, and the file is the winner's whole table (never a mixture)."""
    out, n = tmp_path / "race.csv", 8
    barrier, outcome = threading.Barrier(n), []

    def writer(k: int) -> None:
        table = {name: np.full(200, float(k)) for name in ("t", "q1")}
        barrier.wait()
        try:
            write_setpoints(out, table)
            outcome.append(("ok", k))
        except OutputExistsError:
            outcome.append(("exists", k))

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(n)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    winners = [k for what, k in outcome if what == "ok"]
    assert len(winners) == 1 and len(outcome) == n, f"outcomes of the race: {outcome}"
    table = read_csv(out)
    assert np.all(table["q1"] == winners[0]) and len(table["q1"]) == 200, "a mixed file"
    assert not list(tmp_path.glob(".race*")), "a temporary file was left behind"


def test_failed_export_writes_nothing(tmp_path):
    out = tmp_path / "sp.json"
    with pytest.raises(NonFiniteError):
        write_setpoints(out, {"t": np.array([0.0, 1.0]), "f1": np.array([0.0, np.nan])})
    assert not out.exists() and not list(tmp_path.glob(".sp*")), "half-written output"
