"""fatrop beside IPOPT: the same optimum, both verified on the dense grid, on the shipped
problems (a free duration and the peak epigraph as per-stage states tied stage to
stage); where fatrop fails, the test says which, and the failure is an error."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import pytest

import pmplan
from pmplan.errors import ConfigError, SolveError
from pmplan.model.params import PhysicalConsistencyWarning
from pmplan.planning.problem_file import load_problem

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: the two solvers' objective terms (relative)
SAME_OPTIMUM = 1e-3
#: intervals for these comparisons (seconds per solve)
INTERVALS = 10

warnings.filterwarnings("ignore", category=PhysicalConsistencyWarning)

#: paper_min_deformation is not here: its model compiled with second derivatives takes
#: about 2 min to compile, and at 8 intervals fatrop stopped in another (verified) local
#: optimum, 6 % above IPOPT's (1.875e-7 against 1.770e-7). paper_min_time: see below.
SAME_BY_BOTH = [
    "paper_min_force",
    "paper_min_force_jerk_limited",
    "physical_min_force",
    "paper_min_peak_force",
    "paper_path_time_optimal",
]


def _with(name: str, solver: str):
    problem = load_problem(PROBLEMS / f"{name}.toml")
    tr = dataclasses.replace(problem.transcription, intervals=INTERVALS, solver=solver)
    return dataclasses.replace(problem, transcription=tr)


@pytest.mark.parametrize("name", SAME_BY_BOTH)
def test_fatrop_and_ipopt_give_the_same_verified_optimum(name):
    by_ipopt = pmplan.solve(_with(name, "ipopt"))
    by_fatrop = pmplan.solve(_with(name, "fatrop"))  # raises unless solved and verified
    assert by_fatrop.verification.passed and by_ipopt.verification.passed
    obj = abs(by_ipopt.objective)
    rel = abs(by_fatrop.objective - by_ipopt.objective) / obj
    assert rel < SAME_OPTIMUM, f"{name}: objective fatrop {by_fatrop.objective} vs {obj}"
    # each term's share of the (normalized) objective agrees too: a small regularizer
    # (jerk_l2 beside a peak) may differ more relative to itself, not to the objective
    assert by_ipopt.raw is not None
    problem = _with(name, "ipopt")
    for k, v in by_ipopt.terms.items():
        share = problem.objective[k] / by_ipopt.raw.term_refs[k]
        diff = share * abs(by_fatrop.terms[k] - v)
        assert diff < SAME_OPTIMUM * obj, f"{name}: {k} fatrop {by_fatrop.terms[k]} vs IPOPT {v}"
    assert by_fatrop.raw is not None and "t_proc_fatrop_linear_algebra" in by_fatrop.raw.stats, (
        "the fatrop solve did not run fatrop"
    )


def test_fatrop_fails_on_the_min_time_problem_and_says_so():
    """fatrop does not converge on paper_min_time as shipped (20 intervals, bang-bang
    forces checked at midpoints: measured 1,000 iterations without convergence, where
    IPOPT takes about 140); at 10 intervals it converges to another local optimum. The
    failure is an error naming the solver, never a result."""
    problem = load_problem(PROBLEMS / "paper_min_time.toml")
    tr = dataclasses.replace(problem.transcription, solver="fatrop", ipopt={"max_iter": 60})
    with pytest.raises(SolveError, match=r"paper_min_time\.toml: fatrop did not succeed"):
        pmplan.solve(dataclasses.replace(problem, transcription=tr))


def test_solver_key_in_problem_files(tmp_path):
    text = (PROBLEMS / "paper_min_force.toml").read_text()
    good = tmp_path / "f.toml"
    good.write_text(text.replace('scheme = "radau"', 'scheme = "radau"\nsolver = "fatrop"'))
    assert load_problem(good).transcription.solver == "fatrop"
    bad = tmp_path / "b.toml"
    bad.write_text(text.replace('scheme = "radau"', 'scheme = "radau"\nsolver = "snopt"'))
    with pytest.raises(ConfigError, match=r"b\.toml.*transcription\.solver.*snopt"):
        load_problem(bad)
