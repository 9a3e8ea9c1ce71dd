"""fatrop beside IPOPT: the same optimum, both verified on the dense grid, on the shipped
problems (a free duration and the peak epigraph as per-stage states tied stage to
stage); where fatrop ends elsewhere or fails, the test says which, and a failure is an
error. Figures at 20 and 50 intervals: benchmarks/bench_fatrop.py."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import pytest

import pmplan
from pmplan.errors import ConfigError, SolveError
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.planning.problem_file import load_problem
from pmplan.planning.stages import hessian_couplings, stage_order
from pmplan.planning.transcription import build

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: the two solvers' objectives (relative): 0.01 %, the issue's figure; measured 2.6e-6 to
#: 1.1e-5 at 20 intervals and 2.1e-5 on paper_path_time_optimal at 50 (docs/performance.md)
SAME_OPTIMUM = 1e-4
#: intervals for these comparisons (seconds per solve)
INTERVALS = 20
#: IPOPT's tolerance for the reference optimum. At pmplan's tol = 1e-6 IPOPT stops
#: 0.13 % above the optimum on paper_min_force_jerk_limited at 50 intervals (a flat
#: valley: 0.783423 against 0.782394 at 1e-9, fatrop 0.782411; benchmarks/bench_fatrop.py).
REFERENCE_TOL = 1e-9

warnings.filterwarnings("ignore", category=PhysicalConsistencyWarning)

#: paper_min_time is not here (another local optimum, below); paper_min_deformation
#: neither: its model compiled with second derivatives takes about 2 min to compile (once,
#: cached); then fatrop reaches IPOPT's optimum at 20 and 50 intervals (within 0.003 %,
#: 0.8 / 2.4 s; benchmarks/bench_fatrop.py --only paper_min_deformation).
SAME_BY_BOTH = [
    "paper_min_force",
    "paper_min_force_jerk_limited",
    "physical_min_force",
    "paper_min_peak_force",
    "paper_path_time_optimal",
]


def _with(name: str, solver: str, intervals: int = INTERVALS, **ipopt: float):
    problem = load_problem(PROBLEMS / f"{name}.toml")
    opts = {**problem.transcription.ipopt, **ipopt} if solver == "ipopt" else dict(ipopt)
    tr = dataclasses.replace(problem.transcription, intervals=intervals, solver=solver, ipopt=opts)
    return dataclasses.replace(problem, transcription=tr)


def _same_verified_optimum(name: str, intervals: int) -> None:
    by_ipopt = pmplan.solve(_with(name, "ipopt", intervals, tol=REFERENCE_TOL))
    by_fatrop = pmplan.solve(_with(name, "fatrop", intervals))  # raises unless verified
    assert by_fatrop.verification.passed and by_ipopt.verification.passed
    obj = abs(by_ipopt.objective)
    rel = abs(by_fatrop.objective - by_ipopt.objective) / obj
    assert rel < SAME_OPTIMUM, f"{name}: objective fatrop {by_fatrop.objective} vs {obj}"
    # each term's share of the (normalized) objective agrees too: a small regularizer
    # (jerk_l2 beside a peak) may differ more relative to itself, not to the objective
    assert by_ipopt.raw is not None
    problem = _with(name, "ipopt", intervals)
    for k, v in by_ipopt.terms.items():
        share = problem.objective[k] / by_ipopt.raw.term_refs[k]
        diff = share * abs(by_fatrop.terms[k] - v)
        assert diff < SAME_OPTIMUM * obj, f"{name}: {k} fatrop {by_fatrop.terms[k]} vs IPOPT {v}"
    assert by_fatrop.raw is not None and "t_proc_fatrop_linear_algebra" in by_fatrop.raw.stats, (
        "the fatrop solve did not run fatrop"
    )


@pytest.mark.parametrize("name", SAME_BY_BOTH)
def test_fatrop_and_ipopt_give_the_same_verified_optimum(name):
    _same_verified_optimum(name, INTERVALS)


def test_fatrop_converges_at_50_intervals():
    """With fatrop's own LU pivot tolerance (1e-5) it did not converge at 50 intervals on
    any shipped problem in 1,000 iterations (every step regularized by ~1e2); with
    pmplan's (solver_options.FATROP_DEFAULTS) it does: here the cheapest of them."""
    _same_verified_optimum("paper_path_time_optimal", 50)


@pytest.mark.slow
def test_fatrop_finds_another_local_optimum_of_the_min_time_problem():
    """paper_min_time (free duration, bang-bang forces checked at midpoints) has local
    optima: fatrop ends, verified, in one 0.9 % slower than IPOPT's at 20 intervals
    (0.6 % at 50), about 100 iterations against IPOPT's 55 (about 10 s here)."""
    by_ipopt = pmplan.solve(_with("paper_min_time", "ipopt"))
    by_fatrop = pmplan.solve(_with("paper_min_time", "fatrop"))
    assert by_fatrop.verification.passed, "fatrop's min-time result did not verify"
    rel = (by_fatrop.duration - by_ipopt.duration) / by_ipopt.duration
    assert 0.0 < abs(rel) < 0.02, (
        f"min time: fatrop {by_fatrop.duration} s, IPOPT {by_ipopt.duration} s"
    )


def test_a_fatrop_failure_is_an_error_naming_the_solver():
    """A fatrop solve that does not succeed (here: stopped after 5 iterations) is a
    SolveError naming the problem file and the solver, never a result."""
    problem = _with("paper_min_time", "fatrop", max_iter=5)
    with pytest.raises(SolveError, match=r"paper_min_time\.toml: fatrop did not succeed"):
        pmplan.solve(problem)


def test_the_stage_hessian_blocks_hold_every_second_derivative():
    """CasADi's fatrop interface keeps only the Hessian's diagonal blocks by stage and
    drops the rest: no shipped problem has an entry outside them; a free duration with an
    integral objective does (Radau's last point of interval k is stage k+1's state,
    weighted by h_k, which is stage k's) and is refused at build."""
    for name in ("paper_min_force", "paper_min_peak_force", "paper_min_time"):
        nlp = build(_with(name, "fatrop", 3))
        assert hessian_couplings(nlp, stage_order(nlp)) == [], name
    problem = _with("paper_min_time", "fatrop", 3)
    coupled = dataclasses.replace(problem, objective={"time": 1.0, "force_l2": 1.0})
    with pytest.raises(ConfigError, match=r"transcription\.solver.*couples stage"):
        build(coupled)


def test_solver_key_in_problem_files(tmp_path):
    text = (PROBLEMS / "paper_min_force.toml").read_text()
    good = tmp_path / "f.toml"
    good.write_text(text.replace('scheme = "radau"', 'scheme = "radau"\nsolver = "fatrop"'))
    assert load_problem(good).transcription.solver == "fatrop"
    bad = tmp_path / "b.toml"
    bad.write_text(text.replace('scheme = "radau"', 'scheme = "radau"\nsolver = "snopt"'))
    with pytest.raises(ConfigError, match=r"b\.toml.*transcription\.solver.*snopt"):
        load_problem(bad)
