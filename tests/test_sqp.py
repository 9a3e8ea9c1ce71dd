"""The SQP backend (``[transcription] solver = "sqp"``: CasADi's sqpmethod with the
compiled derivatives) beside IPOPT: on every problem where both converge the same
verified optimum (within SAME_OPTIMUM of the objective), else the SQP run is a
SolveError naming the solver and its status, never a wrong success; its Hessian is the
Lagrangian's (against finite differences); a bad sqpmethod option in a problem file is a
ConfigError naming file, key and value, and exit status 2 from ``pmplan solve``.
Speed side by side: benchmarks/bench_planner.py --backends ipopt,sqp."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from cli_run import run
from solved import shipped_with_solver

import pmplan
from pmplan.errors import ConfigError, SolveError
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.planning.backends import BACKENDS
from pmplan.planning.problem import BoundaryState
from pmplan.planning.problem_file import load_problem
from pmplan.planning.solver_options import SolverOptionError, check_solver_options
from pmplan.planning.sqp import SQP_DEFAULTS, sqp_derivatives
from pmplan.planning.transcription import build

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: the two solvers' objectives (relative)
SAME_OPTIMUM = 1e-3
#: IPOPT's tolerance for the reference optimum (a flat valley: at tol = 1e-6 IPOPT may
#: stop 0.1 % above it; tests/test_fatrop.py)
REFERENCE_TOL = 1e-9
#: intervals of the fast tests (each SQP run well under a second there)
FAST_INTERVALS = 5
#: intervals of the slow sweep: sqpmethod's QPs (qrqp) grow steeply with the size (one
#: QP at 50 intervals took minutes; benchmarks/bench_planner.py --backends ipopt,sqp)
SWEEP_INTERVALS = 8
#: the Hessian against central differences of the gradient (relative to its largest
#: entry) and their step (scaled variables)
HESSIAN_TOL = 1e-5
FD_STEP = 1e-5
#: BlockReflect's eigenvalue margin here, and its square against the exact Hessian's
MARGIN = 1e-6
SQUARE_TOL = 1e-9
#: SQP iterations of a warm re-solve after a small change (a Newton-like method from a
#: nearby primal-dual solution)
WARM_ITERATIONS = 5

warnings.filterwarnings("ignore", category=PhysicalConsistencyWarning)


_with = shipped_with_solver


def _same_optimum_or_solve_error(name: str, intervals: int) -> str:
    """'same' if SQP's verified optimum equals IPOPT's, 'failed' if SQP raised a
    SolveError naming itself and its status (or IPOPT failed too and SQP did not give a
    verified result), AssertionError otherwise."""
    by_ipopt = pmplan.solve(_with(name, "ipopt", intervals, tol=REFERENCE_TOL),
                            raise_on_failure=False)  # fmt: skip
    try:
        by_sqp = pmplan.solve(_with(name, "sqp", intervals))
    except SolveError as exc:
        assert "SQP" in str(exc) and "status" in str(exc), f"{name}: SolveError {exc}"
        r = exc.result  # type: ignore[attr-defined]
        assert not r.success and r.raw is not None and "t_wall_QP" in r.raw.stats, (
            f"{name}: the failed run did not run sqpmethod or claims success"
        )
        return "failed"
    # pmplan.solve raised unless sqpmethod converged and the dense verification passed
    assert by_sqp.success and by_sqp.verification.passed, f"{name}: an unverified success"
    assert by_sqp.raw is not None and "t_wall_QP" in by_sqp.raw.stats, f"{name}: not sqpmethod"
    assert by_ipopt.success, f"{name}: SQP succeeded where IPOPT did not: {by_ipopt.status}"
    rel = abs(by_sqp.objective - by_ipopt.objective) / abs(by_ipopt.objective)
    assert rel < SAME_OPTIMUM, f"{name}: SQP {by_sqp.objective} against IPOPT {by_ipopt.objective}"
    return "same"


def test_sqp_gives_ipopts_verified_optimum():
    """At FAST_INTERVALS sqpmethod with the block-reflected Hessian converges (6
    iterations; its own "regularize" did not in 1,000) to IPOPT's verified optimum."""
    got = _same_optimum_or_solve_error("paper_min_force", FAST_INTERVALS)
    assert got == "same", "SQP did not converge on paper_min_force at 5 intervals"


def test_a_nonconverged_sqp_run_is_a_solve_error_with_its_status():
    """Stopped after 2 iterations (it converges in 6): a SolveError naming the file, the
    solver and sqpmethod's status; with raise_on_failure=False a failed Result."""
    problem = _with("paper_min_force", "sqp", FAST_INTERVALS, max_iter=2)
    with pytest.raises(SolveError, match=r"paper_min_force\.toml: SQP.*Maximum_Iter"):
        pmplan.solve(problem)
    r = pmplan.solve(problem, raise_on_failure=False)
    assert not r.success and r.status == "Maximum_Iterations_Exceeded", r.status


def test_sqp_hessian_is_the_lagrangians():
    """sqpmethod's hess_lag (the full symmetric matrix from the compiled upper triangle)
    against central differences of the Lagrangian's gradient lam_f grad_f + J' lam_g
    (from the compiled first derivatives) at a seeded random point."""
    nlp = build(_with("paper_min_force", "sqp", 3))
    d = nlp.derivatives
    fn = sqp_derivatives(d, nlp.n_variables, nlp.n_constraints)["hess_lag"]
    rng = np.random.default_rng(0)
    w = nlp.x0 + 1e-2 * rng.normal(size=nlp.n_variables)
    lam = rng.normal(size=nlp.n_constraints)

    def grad_l(v: np.ndarray) -> np.ndarray:
        gf = np.asarray(d["grad_f"](v, [])[1]).ravel()
        J = ca.DM(d["jac_g"](v, [])[1]).full()
        return 0.7 * gf + J.T @ lam

    ref = np.zeros((w.size, w.size))
    for i in range(w.size):
        e = np.zeros(w.size)
        e[i] = FD_STEP
        ref[:, i] = (grad_l(w + e) - grad_l(w - e)) / (2 * FD_STEP)
    H = ca.DM(fn(w, [], 0.7, lam)).full()
    err = np.max(np.abs(H - ref)) / np.max(np.abs(ref))
    assert err < HESSIAN_TOL, f"the SQP Hessian differs from finite differences by {err:.3g}"
    assert np.array_equal(H, H.T), "the SQP Hessian is not symmetric"


def test_block_reflect_is_positive_definite_with_the_hessians_magnitudes():
    """BlockReflect's Hessian: symmetric, eigenvalues >= its margin, and its square is
    the exact Hessian's square (each block's eigenvectors kept, |eigenvalues| taken)."""
    nlp = build(_with("paper_min_force", "sqp", 3))
    n_w, n_g = nlp.n_variables, nlp.n_constraints
    exact = sqp_derivatives(nlp.derivatives, n_w, n_g)["hess_lag"]
    conv = sqp_derivatives(nlp.derivatives, n_w, n_g, MARGIN)
    rng = np.random.default_rng(1)
    w, lam = nlp.x0 + 1e-2 * rng.normal(size=n_w), 10.0 * rng.normal(size=n_g)
    H = ca.DM(exact(w, [], 1.0, lam)).full()
    Hc = ca.DM(conv["hess_lag"](w, [], 1.0, lam)).full()
    assert np.linalg.eigvalsh(H).min() < -1e-3, "the test point's Hessian is not indefinite"
    assert np.allclose(Hc, Hc.T, atol=1e-12), "the block-reflected Hessian is not symmetric"
    low = np.linalg.eigvalsh(Hc).min()
    assert low >= MARGIN * (1 - 1e-6), f"the block-reflected Hessian's eigenvalue {low:.3g}"
    err = np.max(np.abs(Hc @ Hc - H @ H)) / np.max(np.abs(H @ H))
    assert err < SQUARE_TOL, f"(H_c)^2 differs from H^2 by {err:.3g}: not |eigenvalues|"


def test_sqp_options_checked_against_sqpmethod():
    for bad, key in (({"tol_pr": -1.0}, "tol_pr"), ({"max_itr": 5}, "max_itr"),
                     ({"qpsol": "hpipm"}, "qpsol"), ({"max_iter": 2.5}, "max_iter"),
                     ({"convexify_strategy": "clip"}, "convexify_strategy")):  # fmt: skip
        with pytest.raises(SolverOptionError) as exc:
            check_solver_options("sqp", bad)
        assert exc.value.key == key, f"{bad}: named {exc.value.key}"
    check_solver_options("sqp", {"max_iter": 50, "qpsol": "osqp", "tol_du": 1e-8})
    rec = BACKENDS["sqp"].record({"max_iter": 50})
    assert rec["name"] == "sqp" and rec["options"]["max_iter"] == 50, rec
    assert rec["options"]["qpsol"] == SQP_DEFAULTS["qpsol"], rec


def test_bad_sqp_option_in_a_problem_file_exits_2(tmp_path, capsys):
    text = (PROBLEMS / "paper_min_force.toml").read_text()
    text = text.replace('scheme = "radau"', 'scheme = "radau"\nsolver = "sqp"')
    bad = tmp_path / "bad_sqp.toml"
    bad.write_text(text + "\n[ipopt]\ntol_pr = -1.0\n")
    with pytest.raises(ConfigError) as exc:
        load_problem(bad)
    msg = str(exc.value)
    assert "bad_sqp.toml" in msg and exc.value.key == "ipopt.tol_pr" and "-1" in msg, msg
    r = run(["solve", bad, "--out", tmp_path / "out"], capsys).check(bad_input=True)
    assert "tol_pr" in r.err and not (tmp_path / "out").exists(), r.err
    good = tmp_path / "good_sqp.toml"
    good.write_text(text)
    assert load_problem(good).transcription.solver == "sqp"


SWEEP = sorted(p.stem for p in PROBLEMS.glob("*.toml"))


@pytest.mark.slow
@pytest.mark.parametrize("name", SWEEP)
def test_every_shipped_problem_same_optimum_or_solve_error(name):
    """Every shipped problem at SWEEP_INTERVALS intervals (not their own sizes: the
    qrqp QPs make sqpmethod minutes per solve there); a [design] problem is refused when
    the Problem is made (a ConfigError naming file, key and value)."""
    if load_problem(PROBLEMS / f"{name}.toml").design is not None:
        with pytest.raises(ConfigError, match=rf"{name}\.toml.*transcription\.solver.*sqp"):
            _with(name, "sqp", SWEEP_INTERVALS)  # the Problem validates itself
        return
    _same_optimum_or_solve_error(name, SWEEP_INTERVALS)


def test_sqp_warm_start_from_a_nearby_solution():
    """After a 2 mm / 1 deg change of the end pose, SQP warm-started from IPOPT's
    primal-dual solution of the unmoved problem reaches IPOPT's verified optimum of the
    moved one in at most WARM_ITERATIONS iterations (prs_min_force: 2 at 50 intervals,
    benchmarks/bench_planner.py --sections warm --backends ipopt,sqp)."""
    base = _with("prs_min_force", "ipopt", FAST_INTERVALS)
    first = pmplan.solve(base)
    delta = np.zeros(base.robot.mechanism.n)
    delta[:2] = [-0.002, np.radians(-1.0)]
    moved = dataclasses.replace(base, end=BoundaryState(base.end.eta + delta))
    tight = dict(moved.transcription.ipopt, tol=REFERENCE_TOL)
    ref = pmplan.solve(dataclasses.replace(
        moved, transcription=dataclasses.replace(moved.transcription, ipopt=tight)))  # fmt: skip
    tr = dataclasses.replace(moved.transcription, solver="sqp", ipopt={})
    warm = pmplan.solve(dataclasses.replace(moved, transcription=tr), initial_guess=first)
    assert warm.raw is not None and "t_wall_QP" in warm.raw.stats, "the warm run was not SQP"
    # the warm NLP keeps the previous one's normalization: compare the terms [SI]
    for k, v in ref.terms.items():
        rel = abs(warm.terms[k] - v) / abs(v)
        assert rel < SAME_OPTIMUM, f"{k}: warm SQP {warm.terms[k]} against IPOPT {v}"
    assert warm.iterations <= WARM_ITERATIONS, f"warm SQP took {warm.iterations} iterations"


def test_sqpmethods_own_regularization_does_not_converge():
    """Why pmplan convexifies block by block: with sqpmethod's own "regularize" (a
    Gershgorin shift of the whole Hessian) the same problem where block-reflect takes 6
    iterations is not solved in 200: a SolveError with sqpmethod's status."""
    problem = _with("paper_min_force", "sqp", FAST_INTERVALS, convexify="sqpmethod",
                    convexify_strategy="regularize")  # fmt: skip
    r = pmplan.solve(problem, raise_on_failure=False)
    assert not r.success and r.iterations == SQP_DEFAULTS["max_iter"], (r.status, r.iterations)
