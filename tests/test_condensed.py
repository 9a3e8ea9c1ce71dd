"""The condensed SQP backend (``[transcription] solver = "condensed"``,
``pmplan.planning.condensed``): its affine map against the closed-form solution of the
chain (a triple integrator with piecewise-constant jerk) and the NLP's own dynamics
rows; on the fixed-duration force problems and the minimum deformation IPOPT's verified
optimum (IPOPT at REFERENCE_TOL); its multipliers satisfy the NLP's KKT stationarity;
the problems it cannot take are a ConfigError naming file, key and value (exit status 2
from ``pmplan solve``); a warm re-solve after a small change converges in a few iterations.
Speed side by side: benchmarks/bench_planner.py --backends ipopt,condensed."""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from cli_run import run
from solved import shipped_with_solver

import pmplan
from pmplan.errors import ConfigError, SolveError
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning
from pmplan.planning.condensed import (
    CONDENSED_DEFAULTS,
    _Pattern,
    condensed_map,
    hessian_chunks,
)
from pmplan.planning.planner import _default_extra
from pmplan.planning.problem import BoundaryState
from pmplan.planning.transcription import build

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
#: the fixed-duration force problems the backend is for
FORCE_PROBLEMS = [
    "paper_min_force",
    "physical_min_force",
    "prs_min_force",
    "paper_min_force_jerk_limited",
]
#: the problems whose optimum it must give: the force problems and the minimum deformation
#: (a sum of squares of the deformation model's outputs)
OPTIMUM_PROBLEMS = [*FORCE_PROBLEMS, "paper_min_deformation"]
#: intervals of the fast tests, and of the slow ones (the benchmark's size)
FAST_INTERVALS = 20
SLOW_INTERVALS = 50
#: the two solvers' objectives (relative)
SAME_OPTIMUM = 1e-3
#: IPOPT's tolerance for the reference optimum (at 1e-6 IPOPT stops 0.1 % above it on
#: paper_min_force_jerk_limited at 50 intervals)
REFERENCE_TOL = 1e-9
#: the affine map against the closed-form chain (scaled states) and the NLP's
#: dynamics rows at the mapped w
MAP_TOL = 1e-10
#: the chunked Hessian product against the dense one (round-off, relative)
CHUNK_TOL = 1e-13
#: NLP stationarity (inf-norm, scaled) with the mapped-back multipliers: the SQP's tol
#: times a margin (the QP's multipliers are exact at the QP's solution, the last step
#: moves w by up to tol)
KKT_TOL = 1e2 * CONDENSED_DEFAULTS["tol"]
#: iterations of a warm re-solve after a 2 mm / 1 deg change (1-3 on the force problems
#: at 50 intervals; benchmarks/bench_planner.py --sections warm --backends ipopt,condensed)
WARM_ITERATIONS = 3
#: the warm and the cold re-solve's terms (relative)
WARM_SAME = 1e-4

warnings.filterwarnings("ignore", category=PhysicalConsistencyWarning)


_with = shipped_with_solver


def _closed_form_states(x_start: np.ndarray, U: np.ndarray, h: float, tau: np.ndarray):
    """The chain's exact states (nx, N, len(tau)) at (k, tau_j) and at the end (nx,):
    x = (p, p_d, p_dd) (n each), the jerk U (n, N) constant on intervals of length h."""
    n, N = U.shape
    X = np.empty((3 * n, N, tau.size))
    z = x_start.reshape(3, n).copy()
    for k in range(N):
        for j, s in enumerate(tau * h):
            p = z[0] + z[1] * s + z[2] * s**2 / 2 + U[:, k] * s**3 / 6
            v = z[1] + z[2] * s + U[:, k] * s**2 / 2
            a = z[2] + U[:, k] * s
            X[:, k, j] = np.concatenate([p, v, a])
        p, v, a = (z[0] + z[1] * h + z[2] * h**2 / 2 + U[:, k] * h**3 / 6,
                   z[1] + z[2] * h + U[:, k] * h**2 / 2, z[2] + U[:, k] * h)  # fmt: skip
        z = np.stack([p, v, a])
    return X, z.ravel()


def test_chunked_hessian_product_is_the_dense_product():
    """M' H M by row chunks (hessian_chunks: each chunk's rows of M and H M cut after its
    last jerk) equals the dense product, for a seeded random H with the sparsity of the
    NLP's Hessian of the Lagrangian (to CHUNK_TOL of the largest entry)."""
    nlp = build(_with("paper_min_force_jerk_limited", "condensed", FAST_INTERVALS))
    cm = condensed_map(nlp)
    rows, cols = (np.asarray(v) for v in nlp.derivatives["hess_lag"].sparsity_out(0).get_triplet())
    rng = np.random.default_rng(1)
    U = sp.csr_matrix((rng.normal(size=rows.size), (rows, cols)), shape=(nlp.n_variables,) * 2)
    H = U + U.T
    chunks = hessian_chunks(H, cm.M)
    HM = np.asarray(H @ cm.M)
    got = np.zeros((cm.M.shape[1],) * 2)
    for r, c in chunks:
        got[:c, :c] += cm.M[r, :c].T @ HM[r, :c]
    want = cm.M.T @ HM
    err = np.abs(got - want).max() / np.abs(want).max()
    assert err < CHUNK_TOL, f"chunked M' H M differs from the dense product by {err:.2e}"
    assert max(c for _, c in chunks) == cm.M.shape[1] and len(chunks) > 1, "no chunking"


def test_pattern_matrices_are_casadis():
    """The CSC matrices built from the derivatives' nonzeros (condensed._Pattern) equal
    CasADi's own conversion, for the constraint Jacobian and the Lagrangian's Hessian at a
    seeded random point."""
    nlp = build(_with("paper_min_force_jerk_limited", "condensed", FAST_INTERVALS))
    rng = np.random.default_rng(2)
    w = nlp.x0 + 0.01 * rng.normal(size=nlp.n_variables)
    lam = rng.normal(size=nlp.n_constraints)
    J = nlp.derivatives["jac_g"](w, np.zeros(0))[1]
    H = nlp.derivatives["hess_lag"](w, np.zeros(0), 1.0, lam)
    for name, value, out in (("jac_g", J, 1), ("hess_lag", H, 0)):
        got = _Pattern.of(nlp.derivatives[name].sparsity_out(out)).matrix(value)
        want = sp.csc_matrix(value.sparse())
        assert got.shape == want.shape and abs(got - want).max() == 0.0, f"{name} differs"


def test_affine_map_is_the_exact_chain():
    """w0 + M v at seeded random jerks: the states are the closed-form chain's at every
    collocation point and at the end (to MAP_TOL, scaled), and the NLP's dynamics rows
    vanish there."""
    nlp = build(_with("paper_min_force", "condensed", FAST_INTERVALS))
    cm = condensed_map(nlp)
    rng = np.random.default_rng(0)
    v = rng.uniform(-1.0, 1.0, cm.u_index.size)
    w = cm.w(v)
    N, n, nx = FAST_INTERVALS, nlp.n_chain, nlp.layout["X"].rows
    sc = nlp.scales
    U = (w[nlp.layout["U"].slice].reshape(n, N, order="F")) * sc.u[:, None]
    cols = w[nlp.layout["X"].slice].reshape(nx, N * nlp.tau.size, order="F")
    Xs = cols.reshape(nx, N, nlp.tau.size)  # column k (d+1) + j: (k, tau_j)
    x_start = Xs[:, 0, 0] * sc.x
    X_ref, end_ref = _closed_form_states(x_start, U, nlp.problem.horizon.duration / N, nlp.tau)
    err = np.max(np.abs(Xs - X_ref / sc.x[:, None, None]))
    assert err < MAP_TOL, f"mapped states differ from the closed-form chain by {err:.2e}"
    end = w[nlp.layout["X_end"].slice]
    err_end = np.max(np.abs(end - end_ref / sc.x))
    assert err_end < MAP_TOL, f"mapped end state differs by {err_end:.2e}"
    g = np.asarray(nlp.derivatives["jac_g"](w, np.zeros(0))[0]).ravel()
    dyn = np.max(np.abs(g[nlp.constraints["dynamics"].slice]))
    assert dyn < MAP_TOL, f"the NLP's dynamics rows are {dyn:.2e} at the mapped w"


def _same_verified_optimum(name: str, intervals: int) -> pmplan.Result:
    by_ipopt = pmplan.solve(_with(name, "ipopt", intervals, tol=REFERENCE_TOL))
    by_cond = pmplan.solve(_with(name, "condensed", intervals))
    # pmplan.solve raised unless the SQP converged and the dense verification passed
    assert by_cond.success and by_cond.verification.passed, f"{name}: an unverified success"
    assert by_cond.raw is not None and "qp_solves" in by_cond.raw.stats, f"{name}: not condensed"
    rel = abs(by_cond.objective - by_ipopt.objective) / abs(by_ipopt.objective)
    assert rel < SAME_OPTIMUM, (
        f"{name}: condensed {by_cond.objective} against IPOPT {by_ipopt.objective} ({rel:.1e})"
    )
    return by_cond


@pytest.mark.parametrize("name", OPTIMUM_PROBLEMS)
def test_condensed_gives_ipopts_verified_optimum(name):
    _same_verified_optimum(name, FAST_INTERVALS)


@pytest.mark.slow
@pytest.mark.parametrize("name", OPTIMUM_PROBLEMS)
def test_condensed_gives_ipopts_verified_optimum_at_50_intervals(name):
    _same_verified_optimum(name, SLOW_INTERVALS)


@pytest.mark.parametrize("name", ["paper_min_force_jerk_limited", "paper_min_deformation"])
def test_mapped_multipliers_satisfy_the_nlps_stationarity(name):
    """At the returned w, grad_f + J_g' lam_g + lam_x of the full NLP (dynamics rows
    and their multipliers from the adjoint solve included) vanishes to KKT_TOL, and the
    multipliers of the active jerk limits are not all zero."""
    problem = _with(name, "condensed", FAST_INTERVALS)
    nlp = build(problem, extra=_default_extra(problem))
    raw = nlp.solve()
    assert raw.success, raw.status
    p = np.zeros(0)
    grad = np.asarray(nlp.derivatives["grad_f"](raw.w, p)[1]).ravel()
    J = nlp.derivatives["jac_g"](raw.w, p)[1].sparse()
    r = grad + J.T @ raw.lam_g + raw.lam_x
    assert np.max(np.abs(r)) < KKT_TOL, f"NLP stationarity {np.max(np.abs(r)):.2e}"
    lam_u = raw.lam_x[nlp.layout["U"].slice]
    assert np.any(lam_u != 0.0), "no jerk limit is active: the test checks less than it says"


@pytest.mark.parametrize(
    ("name", "why"),
    [("paper_min_time", "free duration"), ("paper_min_peak_force", "force_peak")],
)
def test_problems_it_cannot_take_are_refused(name, why):
    with pytest.raises(ConfigError, match=rf"{name}\.toml.*transcription\.solver.*condensed"):
        _with(name, "condensed", FAST_INTERVALS)  # the Problem validates itself
    try:
        _with(name, "condensed", FAST_INTERVALS)
    except ConfigError as exc:
        assert exc.key == "transcription.solver" and why in str(exc), str(exc)


def test_refused_problem_file_exits_2(tmp_path, capsys):
    text = (PROBLEMS / "paper_min_time.toml").read_text()
    assert 'scheme = "radau"' in text
    bad = tmp_path / "free_T_condensed.toml"
    bad.write_text(text.replace('scheme = "radau"', 'scheme = "radau"\nsolver = "condensed"'))
    r = run(["solve", bad, "--out", tmp_path / "out"], capsys).check(bad_input=True)
    assert "transcription.solver" in r.err and "free_T_condensed.toml" in r.err, r.err
    assert not (tmp_path / "out").exists(), "output written for a refused problem"


def test_bad_condensed_option_is_a_config_error():
    with pytest.raises(ConfigError) as exc:
        _with("paper_min_force", "condensed", FAST_INTERVALS, screen=-1.0)
    assert exc.value.key == "ipopt.screen" and "-1" in str(exc.value), str(exc.value)
    with pytest.raises(ConfigError) as exc:
        _with("paper_min_force", "condensed", FAST_INTERVALS, mu_init=0.1)
    assert exc.value.key == "ipopt.mu_init", str(exc.value)


def test_a_nonconverged_run_is_a_solve_error():
    """Stopped after 1 iteration (it takes 3): a SolveError naming the solver and status."""
    problem = _with("paper_min_force", "condensed", FAST_INTERVALS, max_iter=1)
    with pytest.raises(SolveError, match=r"paper_min_force\.toml: condensed SQP.*Maximum_Iter"):
        pmplan.solve(problem)


def test_warm_re_solve_after_a_small_change():
    """After a 2 mm / 1 deg change of the end pose, warm from the unmoved problem's
    condensed result: at most WARM_ITERATIONS iterations, the cold re-solve's terms."""
    base = _with("paper_min_force", "condensed", FAST_INTERVALS)
    first = pmplan.solve(base)
    delta = np.zeros(base.robot.mechanism.n)
    delta[:2] = [-0.002, np.radians(-1.0)]
    moved = dataclasses.replace(base, end=BoundaryState(base.end.eta + delta))
    cold = pmplan.solve(moved)
    warm = pmplan.solve(moved, initial_guess=first)
    assert warm.raw is not None and "qp_solves" in warm.raw.stats, "the warm run was not condensed"
    assert warm.iterations <= WARM_ITERATIONS, f"warm took {warm.iterations} iterations"
    assert warm.iterations < cold.iterations, (warm.iterations, cold.iterations)
    for k, v in cold.terms.items():  # the warm NLP keeps the previous normalization
        rel = abs(warm.terms[k] - v) / abs(v)
        assert rel < WARM_SAME, f"{k}: warm {warm.terms[k]} against cold {v}"


def test_the_run_holds_blas_to_one_thread(monkeypatch):
    """The SQP's dense products run with BLAS at one thread (threadpoolctl), whatever the
    process's setting, and the setting is restored after the run."""
    from threadpoolctl import threadpool_info, threadpool_limits

    import pmplan.planning.condensed as cd

    seen: list[list[int]] = []
    inner = cd._run_condensed

    def spy(*args, **kwargs):
        seen.append([lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"])
        return inner(*args, **kwargs)

    monkeypatch.setattr(cd, "_run_condensed", spy)
    with threadpool_limits(limits=2, user_api="blas"):
        before = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
        pmplan.solve(_with("prs_min_force", "condensed", 5))
        after = [lib["num_threads"] for lib in threadpool_info() if lib["user_api"] == "blas"]
    assert seen and all(n == 1 for n in seen[0]), f"BLAS threads during the run: {seen}"
    assert after == before, f"BLAS threads {before} before the run, {after} after"
