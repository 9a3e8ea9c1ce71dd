"""One Result type for solved and loaded results (issue 20): a solve written as a result
directory and loaded back gives the same Result (every field the files hold), a Result
evaluates at any time whether solved or loaded, and a result directory written before
the one type (tests/data/result_before_one_type, by pmplan solve at commit 34ee1d6, its
problem.toml beside it) still loads to the figures its files hold."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pytest
from cli_run import run

import pmplan
from pmplan.cli.solve import write_result
from pmplan.control.solution import LoadedResult
from pmplan.io.csvfile import read_csv
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.planning.result import Result

OLD = Path(__file__).resolve().parent / "data" / "result_before_one_type"
#: CSV and JSON write floats with repr: read back, they are the same doubles
ROUND_TRIP = 0.0
#: the polynomials evaluated at the dense grid's times against the dense trajectory
#: (relative to each column's peak): the same polynomials, evaluated by two routes
EVALUATE_TOL = 1e-9

warnings.filterwarnings("ignore", category=PhysicalConsistencyWarning)


@pytest.fixture(scope="module")
def solved() -> tuple[pmplan.Problem, Result]:
    """The small problem of the old fixture (4 intervals), solved now."""
    problem = pmplan.load_problem(OLD / "problem.toml")
    return problem, pmplan.solve(problem)


@pytest.fixture(scope="module")
def loaded(solved, tmp_path_factory) -> Result:
    problem, result = solved
    out = tmp_path_factory.mktemp("rt") / "result"
    write_result(result, problem, out, force=False)
    return pmplan.load_result(out)


def _same_columns(got: dict, want: dict, what: str, tol: float) -> None:
    assert set(got) == set(want), f"{what}: columns {sorted(set(got) ^ set(want))} differ"
    for k, w in want.items():
        scale = max(float(np.max(np.abs(w))), 1e-12)
        err = float(np.max(np.abs(np.asarray(got[k]) - w))) / scale
        assert err <= tol, f"{what}: column {k} off by {err:.3g} of its peak"


def test_solve_write_load_gives_the_same_result(solved, loaded) -> None:
    problem, result = solved
    assert type(loaded) is Result and LoadedResult is Result, "two result types"
    fields = ("name", "success", "status", "objective", "terms", "duration", "iterations",
              "n_variables", "n_constraints", "compatibility", "design", "robot_file")  # fmt: skip
    for name in fields:
        assert getattr(loaded, name) == getattr(result, name), (
            f"{name}: loaded {getattr(loaded, name)!r}, solved {getattr(result, name)!r}"
        )
    assert loaded.verification == result.verification, "the verification changed on the way"
    _same_columns(loaded.trajectory.columns(), result.trajectory.columns(), "trajectory",
                  ROUND_TRIP)  # fmt: skip
    np.testing.assert_array_equal(loaded.f, result.f, err_msg="forces")
    copy = loaded.robot.params  # robot.toml: the problem's robot file, copied
    assert copy.source == str(loaded.directory / "robot.toml"), copy.source
    assert copy.with_changes(source=result.robot.params.source) == result.robot.params, (
        "robot.toml is not the problem's robot"
    )
    # the figures of summary.json, recomputed from either Result (times are the solve's)
    want = json.loads(json.dumps(result.summary(), default=np.ndarray.tolist))
    got = json.loads(json.dumps(loaded.summary(), default=np.ndarray.tolist))
    assert got == want, "summary() of the loaded result differs from the solved one's"
    assert loaded.raw is None and result.raw is not None
    with pytest.raises(ValueError, match="solved here"):
        _ = result.directory


def test_solved_and_loaded_results_evaluate_alike(solved, loaded) -> None:
    """evaluate(t) of a solved Result (no file) is its dense trajectory at the grid's
    times, and the loaded Result's evaluate gives the same motion."""
    _, result = solved
    t = result.trajectory.t
    here = result.evaluate(t).columns()
    want = {k: v for k, v in result.trajectory.columns().items() if k in here}
    _same_columns({k: here[k] for k in want}, want, "solved evaluate vs trajectory",
                  EVALUATE_TOL)  # fmt: skip
    _same_columns(loaded.evaluate(t).columns(), here, "loaded vs solved evaluate", ROUND_TRIP)


def test_a_loaded_result_warm_starts_a_solve(solved, loaded) -> None:
    problem, result = solved
    again = pmplan.solve(problem, initial_guess=loaded)
    assert again.success, again.status
    assert abs(again.objective - result.objective) <= 1e-6 * abs(result.objective), (
        f"warm start from the loaded result: {again.objective} vs {result.objective}"
    )


def test_a_result_directory_of_the_previous_writer_still_loads(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    d = OLD / "result"
    old = pmplan.load_result(d)
    summary = json.loads((d / "summary.json").read_text())
    csv = read_csv(d / "trajectory.csv")
    assert old.name == summary["problem"] == "fixture_min_force"
    assert (old.status, old.success, old.iterations) == (
        summary["status"], summary["success"], summary["iterations"]
    ), "status / success / iterations"  # fmt: skip
    assert old.objective == summary["objective"] and old.terms == summary["objective_terms"]
    assert old.duration == summary["duration_s"] == 0.5
    v = summary["verification"]
    assert old.verification.passed is v["passed"] is True
    assert old.verification.max_limit_violation == v["max_limit_violation_rel"]
    assert old.verification.violations == v["violations_rel"]
    assert old.robot_file == summary["robot_file"]
    _same_columns(old.trajectory.columns(), csv, "old trajectory.csv", ROUND_TRIP)
    np.testing.assert_array_equal(old.peak_forces, summary["peak_abs_force_N"])
    assert (
        old.robot.params.source == str(d / "robot.toml")
        or Path(old.robot.params.source) == d / "robot.toml"
    ), old.robot.params.source
    # the motion its polynomials give is the file's, and the control commands read it
    ev = old.evaluate(csv["t"]).columns()  # (no deformation columns: those are the CSV's)
    shared = [k for k in csv if k in ev]
    assert len(shared) >= 10, f"evaluate gives {sorted(ev)}"
    _same_columns({k: ev[k] for k in shared}, {k: csv[k] for k in shared},
                  "old polynomials vs trajectory.csv", EVALUATE_TOL)  # fmt: skip
    out = tmp_path / "setpoints.csv"
    run(["export", str(d), "--out", str(out), "--rate", "200"], capsys).check(bad_input=False)
    assert read_csv(out)["t"][-1] == pytest.approx(0.5, rel=1e-12)


def test_a_relaxed_start_round_trips_in_summary(solved, tmp_path: Path) -> None:
    """summary.json records a relaxed start (verification.start_relaxation), and a
    loaded result reads it back, not passed; an unrelaxed one writes no such key."""
    problem, result = solved
    assert "start_relaxation" not in result.summary()["verification"]
    ver = dataclasses.replace(result.verification, passed=False,
                              start_relaxation={"phi_d": 0.25})  # fmt: skip
    relaxed = dataclasses.replace(result, verification=ver, success=False)
    write_result(relaxed, problem, tmp_path / "relaxed", force=False)
    back = pmplan.load_result(tmp_path / "relaxed")
    assert back.verification.start_relaxation == {"phi_d": 0.25}
    assert not back.verification.passed and not back.success
