"""The default solver "auto": the condensed SQP where it takes the problem, else IPOPT,
and IPOPT again where the condensed run does not converge (issue 20: "the default picks
the fastest that converges")."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import pytest
from cli_run import run
from solved import shipped_with_solver

import pmplan
from pmplan.errors import ConfigError
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.planning.backends import BACKENDS, get_backend
from pmplan.planning.problem_file import load_problem
from pmplan.planning.transcription import build

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: the shipped problems the condensed SQP takes (fixed duration, force_l2 / jerk_l2 /
#: deformation_l2, no IPOPT option)
CONDENSED = {"paper_min_force", "paper_min_force_jerk_limited", "physical_min_force",
             "prs_min_force", "paper_min_deformation"}  # fmt: skip
#: intervals of these tests
INTERVALS = 10
#: the auto result against IPOPT's at a tight tolerance (relative objective)
SAME_OPTIMUM = 1e-3
REFERENCE_TOL = 1e-9

warnings.filterwarnings("ignore", category=PhysicalConsistencyWarning)


def _shipped() -> list[str]:
    return sorted(p.stem for p in PROBLEMS.glob("*.toml") if p.stem != "infeasible_too_fast")


@pytest.mark.parametrize("name", _shipped())
def test_auto_picks_condensed_exactly_for_the_problems_it_takes(name):
    """The shipped files name no solver: auto runs the condensed SQP on the fixed-duration
    force problems and the minimum deformation, IPOPT on the others (free durations,
    paths, peaks, [design], an IPOPT option table)."""
    problem = load_problem(PROBLEMS / f"{name}.toml")
    assert problem.transcription.solver == "auto", f"{name}: the default is not auto"
    want = "condensed" if name in CONDENSED else "ipopt"
    got = get_backend("auto").chosen(problem).name
    assert got == want, f"{name}: auto picks {got}, expected {want}"


def test_an_ipopt_option_keeps_ipopt():
    """An option only IPOPT has (the user tuned IPOPT) picks IPOPT; tol and max_iter,
    which both take, keep the condensed SQP."""
    base = shipped_with_solver("paper_min_force", "auto", INTERVALS)
    tuned = dataclasses.replace(
        base,
        transcription=dataclasses.replace(base.transcription, ipopt={"mu_strategy": "monotone"}),
    )
    shared = dataclasses.replace(
        base, transcription=dataclasses.replace(base.transcription, ipopt={"tol": 1e-7})
    )
    auto = get_backend("auto")
    assert auto.chosen(tuned).name == "ipopt", "mu_strategy should keep IPOPT"
    assert auto.chosen(shared).name == "condensed", "tol alone should keep the condensed SQP"


def test_options_are_checked_as_ipopts():
    problem = shipped_with_solver("paper_min_force", "auto", INTERVALS)
    with pytest.raises(ConfigError, match="no_such_option"):
        dataclasses.replace(
            problem,
            transcription=dataclasses.replace(problem.transcription, ipopt={"no_such_option": 1}),
        )


def test_auto_gives_ipopts_verified_optimum_and_says_which_ran():
    """The default's result is IPOPT's optimum at a tight tolerance (within SAME_OPTIMUM),
    by the condensed SQP, and verified."""
    by_auto = pmplan.solve(shipped_with_solver("paper_min_force", "auto", INTERVALS))
    by_ipopt = pmplan.solve(
        shipped_with_solver("paper_min_force", "ipopt", INTERVALS, tol=REFERENCE_TOL)
    )
    assert by_auto.raw is not None and by_auto.raw.stats["backend"] == "condensed"
    assert "fallback" not in by_auto.raw.stats, by_auto.raw.stats
    rel = abs(by_auto.objective - by_ipopt.objective) / abs(by_ipopt.objective)
    assert rel < SAME_OPTIMUM, f"auto {by_auto.objective} against IPOPT {by_ipopt.objective}"
    assert by_auto.verification.passed


def test_a_condensed_run_that_fails_is_run_again_by_ipopt(monkeypatch):
    """An injected failure of the condensed run: IPOPT solves it from the same start, the
    result is IPOPT's (its status, verified), the condensed status kept, both times added."""
    cond = BACKENDS["condensed"]
    real = type(cond).solve

    def failing(self, nlp, verbose, x0, lam_x0, lam_g0, progress):
        out = real(self, nlp, verbose, x0, lam_x0, lam_g0, progress)
        stats = {**out.stats, "success": False, "return_status": "Injected_Failure"}
        return dataclasses.replace(out, stats=stats, elapsed=1.0)  # 1 s: seen in the sum

    monkeypatch.setattr(type(cond), "solve", failing)
    problem = shipped_with_solver("paper_min_force", "auto", INTERVALS)
    result = pmplan.solve(problem)
    stats = result.raw.stats
    assert stats["backend"] == "ipopt", stats
    assert stats["fallback"] == "condensed: Injected_Failure", stats
    assert result.success and result.verification.passed
    assert result.solve_time > 1.0, "the failed run's time is not in the solve time"
    alone = pmplan.solve(shipped_with_solver("paper_min_force", "ipopt", INTERVALS))
    rel = abs(result.objective - alone.objective) / abs(alone.objective)
    assert rel < 1e-9, f"the fallback's optimum {result.objective} is not IPOPT's {alone.objective}"


def test_summary_names_the_solver_that_ran(tmp_path, capsys):
    text = (PROBLEMS / "paper_min_force.toml").read_text()
    text = text.replace("intervals = 20", f"intervals = {INTERVALS}")
    assert f"intervals = {INTERVALS}" in text, "the shipped problem changed: adapt the test"
    prob = tmp_path / "p.toml"
    prob.write_text(text)
    r = run(["solve", prob, "--out", tmp_path / "out"], capsys)
    assert r.status == 0, r.err
    assert "iterations by condensed SQP" in r.out, f"the solver is not named: {r.out}"
    solver = json.loads((tmp_path / "out" / "summary.json").read_text())["provenance"]["solver"]
    assert solver["name"] == "auto" and solver["ran"] == "condensed", solver
    assert set(solver["options"]) >= {"tol", "max_iter", "screen"}, solver["options"]


def test_the_replanner_takes_auto_and_runs_ipopt():
    problem = shipped_with_solver("paper_min_force", "auto", INTERVALS)
    planner = pmplan.Replanner(problem)
    result = planner.solve()
    assert result.success and result.raw is not None
    assert "backend" not in result.raw.stats or result.raw.stats["backend"] == "ipopt"


def test_sizes_unchanged_by_the_choice():
    """auto builds IPOPT's NLP (same form): the same variables and constraints."""
    for name in ("paper_min_time", "paper_min_force"):
        a = build(shipped_with_solver(name, "auto", INTERVALS))
        b = build(shipped_with_solver(name, "ipopt", INTERVALS))
        assert (a.n_variables, a.n_constraints) == (b.n_variables, b.n_constraints), name
        assert (a.lbx == b.lbx).all() and (a.x0 == b.x0).all(), f"{name}: another NLP"
