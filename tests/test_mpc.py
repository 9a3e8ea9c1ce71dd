"""Model-predictive control along a plan (pmplan.control.mpc, pmplan track --mpc).

Independent references: the condensed prediction against a step-by-step simulation of
the linear model; the linear model against an RK4 integration of the model's forward
dynamics; the QP's solution against the optimality conditions of a bound-constrained QP;
and the Exudyn engine (which shares nothing with pmplan's dynamics) as the plant, with
feedforward + PD in the same run as the yardstick.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from solved import MIN_FORCE, ROOT, solve_to

import pmplan
import pmplan.control.mpc as mpc_module
from pmplan.cli.app import main
from pmplan.control.mpc import MPC, MPCOptions
from pmplan.control.tracking import Mismatch, TrackingOptions, kick, mpc_ratio, track
from pmplan.io.csvfile import read_csv

#: The condensed prediction equals the step-by-step one to this (relative to its peak).
CONDENSE_TOL_REL = 1e-10
#: One sample of the linear model against RK4 of the forward dynamics (relative to the
#: deviation after the sample); the deviation's size and the RK4 substeps.
LINEAR_TOL_REL = 2e-3
DEVIATION = 1e-5
RK4_STEPS = 20
#: Optimality of the QP's solution: the projected gradient, relative to the gradient at
#: v = 0 [-]; a bound counts as active within BOUND_ACTIVE [N].
KKT_TOL_REL = 1e-6
BOUND_ACTIVE = 1e-6
#: Tight force limit [N] for the constrained-QP checks, the start error [m or rad], and
#: the steps checked from there.
F_TIGHT = 260.0
START_ERROR = 2e-3
WARM_STEPS = 30
#: The box check: the lower z bound raised above the plan's start [m]; after SETTLE_STEPS
#: the state is inside to BOX_TOL [m], while the unconstrained MPC stays outside by more.
BOX_RAISE = 3e-3
SETTLE_STEPS = 25
BOX_TOL = 1e-6
#: The engine with no mismatch (engine step = MPC sample time = STEP [s]), the box not
#: enforced: the MPC follows q [m] and eta [SI] to these (measured 3.9e-7 m and 3.3e-6).
STEP = 1e-3
Q_TOL = 4e-6
ETA_TOL = 3e-5
#: The MPC's sample of the engine's actuator state equals the engine's stored q to [m].
SAMPLE_TOL = 1e-15
#: The same with the box: the plan itself leaves it (z by 12.5 um near its end, within the
#: planner's dense-grid tolerance); the engine's z stays within BOX_ENGINE_TOL [m] of it
#: (measured 3.1 um: the row is linearized in eta, and the next sample is not
#: constrained), less than BOX_SHARE of the plan's excursion; FF+PD follows the plan out.
BOX_ENGINE_TOL = 5e-6
BOX_SHARE = 0.4
#: Under +20 % payload, friction and a kick, the MPC's error over FF+PD's (settled max and
#: RMS, q and eta) must not exceed this [-] (issue 20: at most half).
MPC_RATIO_TOL = 0.5
#: The mismatch of the issue-20 comparison: viscous [N s/m], Coulomb [N], force limit [N].
VISCOUS, COULOMB, F_LIMIT = 50.0, 5.0, 400.0
#: A force limit [N] that binds under that mismatch (the plan with +20 % payload needs
#: about 300 N at its start).
F_BINDING = 310.0


#: The plan these tests were measured on: IPOPT's (an interior point, its theta inside the
#: box on the dense grid). The condensed SQP's optimum of the same problem (the "auto"
#: default) puts theta on its lower bound, 3e-6 rad past it between collocation points,
#: and the MPC's soft box then corrects the plan from the start.
PLAN = MIN_FORCE.replace("degree = 3", 'degree = 3\nsolver = "ipopt"')


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    return pmplan.load_result(solve_to(tmp_path_factory.mktemp("mpc"), PLAN))


@pytest.fixture(scope="module")
def mpc(result):
    return MPC.from_result(result, MPCOptions(box=False, strokes=False, observer_gain=0.0))


def _closed_loop(mpc: MPC, x0: np.ndarray, steps: int, d: np.ndarray | None = None):
    """The MPC on its own linear model (plant = A, B, plus an input disturbance d [N]):
    the states x (steps + 1, 2n), the commands f (steps, m), the step infos."""
    d = np.zeros(mpc.m) if d is None else d
    xs, fs, infos = [x0], [], []
    x = x0
    m = mpc.m
    for k in range(steps):
        dq = mpc.T[k] @ x
        f, info = mpc.step(k * mpc.options.sample_time, mpc.q_ref[k] + dq[:m],
                           mpc.q_d_ref[k] + dq[m:])  # fmt: skip
        x = mpc.A[k] @ x + mpc.B[k] @ (f - mpc.f_bar[k] + d)
        xs.append(x)
        fs.append(f)
        infos.append(info)
    return np.array(xs), np.array(fs), infos


def test_condensed_prediction_matches_simulation(mpc):
    rng = np.random.default_rng(20)
    n, m, N = mpc.n, mpc.m, mpc.N
    for k in (0, mpc.K // 2, mpc.K - 3):
        x0 = rng.standard_normal(2 * n) * 1e-4
        v = rng.standard_normal(N * m) * 10.0
        Gam, free, _, _ = mpc.condense(k, x0)
        X = (free + Gam.reshape(N * 2 * n, -1) @ v).reshape(N, 2 * n)
        x = x0
        for i in range(N):
            x = mpc.A[k + i] @ x + mpc.B[k + i] @ v[i * m : (i + 1) * m]
            err = np.abs(X[i] - x).max() / np.abs(x).max()
            assert err <= CONDENSE_TOL_REL, f"sample {k}, stage {i + 1}: off by {err:.3g}"


def test_linear_model_matches_the_forward_dynamics(result, mpc):
    """x_{k+1} = A x_k + B (f - f_bar) against RK4 of eta_dd = FD(eta, eta_d, f) over T_s."""
    robot, Ts, n = result.robot, mpc.options.sample_time, mpc.n
    rng = np.random.default_rng(4)
    for k in (5, mpc.K // 3, 2 * mpc.K // 3):
        t = k * Ts
        e, ed, _ = (a[0] for a in result.polynomial.state(np.array([t])))
        x0 = rng.standard_normal(2 * n) * DEVIATION
        x0[n:] *= 10.0  # velocities [SI/s]
        df = rng.standard_normal(mpc.m) * 5.0
        f = mpc.f_bar[k] + df
        y = np.concatenate([e + x0[:n], ed + x0[n:]])

        def rhs(y: np.ndarray, f: np.ndarray = f) -> np.ndarray:
            acc = robot.forward_dynamics(y[:n], y[n:], f)
            return np.concatenate([y[n:], np.ravel(acc)])

        h = Ts / RK4_STEPS
        for _ in range(RK4_STEPS):
            k1 = rhs(y)
            k2 = rhs(y + 0.5 * h * k1)
            k3 = rhs(y + 0.5 * h * k2)
            k4 = rhs(y + h * k3)
            y = y + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        e1, ed1, _ = (a[0] for a in result.polynomial.state(np.array([t + Ts])))
        got = y - np.concatenate([e1, ed1])
        want = mpc.A[k] @ x0 + mpc.B[k] @ df
        err = np.abs(got - want).max() / np.abs(want).max()
        assert err <= LINEAR_TOL_REL, f"sample {k}: linear model off by {err:.3g} of the deviation"


def test_on_the_plan_the_command_is_the_plans_force(result):
    """A perfect plant started on the plan: the MPC gives the plan's (held) forces."""
    ctl = MPC.from_result(result)
    xs, fs, infos = _closed_loop(ctl, np.zeros(2 * ctl.n), 50)
    peak = np.abs(ctl.f_bar).max()
    assert np.abs(fs - ctl.f_bar[:50]).max() <= 1e-9 * peak, "off the plan's forces"
    assert np.abs(xs).max() <= 1e-12, "the linear plant left the plan"
    assert all(i.path == "closed_form" and not i.saturated for i in infos)


def _assert_bound_qp_optimum(ctl: MPC, k: int, x0: np.ndarray, what: str) -> bool:
    """ctl.v (the step's solution at sample k from x0) satisfies the optimality conditions
    of the bound-constrained QP (no soft rows); whether a bound is active."""
    Gam, free, H, g = ctl.condense(k, x0)
    _, lb, ub = ctl.force_bounds(k)
    assert lb is not None and ub is not None
    v = ctl.v
    grad = H @ v + g
    scale = np.abs(g).max()
    at_lo, at_hi = v <= lb + BOUND_ACTIVE, v >= ub - BOUND_ACTIVE
    assert np.all(v >= lb - BOUND_ACTIVE) and np.all(v <= ub + BOUND_ACTIVE), (
        f"{what}: bound broken"
    )
    inside = ~(at_lo | at_hi)
    assert np.abs(grad[inside]).max() <= KKT_TOL_REL * scale, f"{what}: not stationary"
    assert np.all(grad[at_lo] >= -KKT_TOL_REL * scale), f"{what}: a lower bound pulls wrong"
    assert np.all(grad[at_hi] <= KKT_TOL_REL * scale), f"{what}: an upper bound pulls wrong"
    return bool(at_lo.any() or at_hi.any())


def test_force_limit_is_a_bound_of_the_qp(result):
    """From a large start error under a tight limit, every step's solution satisfies the
    optimality conditions of the bound-constrained QP and the limit, unclipped: the first
    by DAQP, later ones warm-started on the shifted active set."""
    ctl = MPC.from_result(
        result, MPCOptions(f_max=F_TIGHT, box=False, strokes=False, observer_gain=0.0)
    )
    n = ctl.n
    x = np.zeros(2 * ctl.n)
    x[0] = START_ERROR
    k0 = 10
    Gam, free, H, g = ctl.condense(k0, x)
    _, lb, ub = ctl.force_bounds(k0)
    assert lb is not None and ub is not None
    v_free = -np.linalg.solve(H, g)
    assert np.any(v_free < lb) or np.any(v_free > ub), "the limit should bind here"
    paths = []
    for k in range(k0, k0 + WARM_STEPS):
        dq = ctl.T[k] @ x
        f, info = ctl.step(k * ctl.options.sample_time, ctl.q_ref[k] + dq[:n],
                           ctl.q_d_ref[k] + dq[n:])  # fmt: skip
        assert info.qp_status in ("", "solved") and not info.saturated, info
        assert np.all(np.abs(f) <= F_TIGHT), f"command {f} beyond {F_TIGHT} N"
        if info.path != "closed_form":
            _assert_bound_qp_optimum(ctl, k, x, f"sample {k} ({info.path})")
        paths.append(info.path)
        x = ctl.A[k] @ x + ctl.B[k] @ (f - ctl.f_bar[k])
    assert paths[0] == "qp", f"the first constrained step is DAQP's, not {paths[0]}"
    assert "warm" in paths, f"no step was warm-started: {paths}"
    print(f"\npaths: {''.join(p[0] for p in paths)}")


def test_a_bad_qp_solution_is_clipped_and_reported(result, monkeypatch):
    """The saturation invariant: whatever the QP returns, |f| <= f_max, and a step that
    had to clip says so and is counted."""
    ctl = MPC.from_result(result, MPCOptions(f_max=F_TIGHT, box=False, strokes=False))
    real = mpc_module._QPSolver.solve

    def too_big(self, *blocks):
        z, lam_x, lam_a, _ = real(self, *blocks)
        return 3.0 * z + 1e3, lam_x, lam_a, "inaccurate"

    monkeypatch.setattr(mpc_module._QPSolver, "solve", too_big)
    x0 = np.zeros(2 * ctl.n)
    x0[0] = START_ERROR
    _, fs, infos = _closed_loop(ctl, x0, 5)
    assert np.all(np.abs(fs) <= F_TIGHT), f"a command beyond {F_TIGHT} N: {np.abs(fs).max()}"
    qp = [i for i in infos if i.path == "qp"]
    assert qp and all(i.saturated for i in qp), "clipped steps not flagged"
    assert ctl.stats.saturated == len(qp) and ctl.stats.qp_failed == len(qp)


def test_the_box_is_a_constraint(result):
    """With the box's lower z raised above the plan's start, the MPC keeps z inside;
    without the box it follows the plan outside."""
    eta0 = result.evaluate(np.zeros(1)).eta[0]
    ws = result.robot.params.workspace
    lower = np.array(ws.lower, float)
    lower[0] = eta0[0] + BOX_RAISE
    boxed = MPC.from_result(result, MPCOptions(eta_lower=tuple(lower), strokes=False))
    free = MPC.from_result(result, MPCOptions(box=False, strokes=False))
    steps = SETTLE_STEPS + 30
    xs_b, _, infos = _closed_loop(boxed, np.zeros(2 * boxed.n), steps)
    xs_f, _, _ = _closed_loop(free, np.zeros(2 * free.n), steps)
    z_b = boxed.eta_ref[: steps + 1, 0] + xs_b[:, 0]
    z_f = free.eta_ref[: steps + 1, 0] + xs_f[:, 0]
    out = boxed.eta_ref[: steps + 1, 0] < lower[0] - 10 * BOX_TOL  # the plan is outside
    sel = out & (np.arange(steps + 1) >= SETTLE_STEPS)
    assert sel.sum() >= 10, "the plan should stay below the raised bound for a while"
    below = lower[0] - z_b[sel].min()
    assert below <= BOX_TOL, f"z below the box by {below:.3g} m"
    assert np.all(z_f[sel] < lower[0] - 10 * BOX_TOL), "without the box the MPC should follow"
    assert any(i.path != "closed_form" for i in infos), "the box never reached the QP"


def test_options_are_checked(result):
    for bad in ({"horizon": 0}, {"sample_time": 0.0}, {"damping": 0.5},
                {"observer_gain": 2.0}, {"f_max": -1.0}):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad))):
            MPCOptions(**bad)
    opts = TrackingOptions(step=STEP, mpc=MPCOptions(sample_time=1.5 * STEP))
    with pytest.raises(ValueError, match="multiple of the engine step"):
        track(result, opts, controller="mpc")


def test_mpc_follows_the_plan_in_the_engine(result, monkeypatch):
    """No mismatch: the MPC follows the plan; it samples the engine's state at t_k (the
    zero-order hold's sample is the engine's stored state there, exactly)."""
    seen: dict[int, np.ndarray] = {}
    step = MPC.step

    def spy(self, t, q, q_d):
        seen[round(t / self.options.sample_time)] = np.array(q, float)
        return step(self, t, q, q_d)

    monkeypatch.setattr(MPC, "step", spy)
    opts = TrackingOptions(step=STEP, mpc=MPCOptions(box=False))
    run = track(result, opts, "MPC", controller="mpc")
    Ts = opts.mpc.sample_time if opts.mpc else STEP
    for k, q in seen.items():
        i = int(np.searchsorted(run.t, k * Ts - 1e-12))
        assert np.abs(q - run.q[i]).max() <= SAMPLE_TOL, f"sample {k}: MPC saw {q}, not {run.q[i]}"
    assert not run.failed and run.controller == "mpc", run.findings
    assert run.q_error_max.max() <= Q_TOL, f"q error {run.q_error_max}"
    assert run.eta_error_max.max() <= ETA_TOL, f"eta error {run.eta_error_max}"
    st = run.mpc
    # one step per sample of the hold intervals [0, T): t_k = k T_s < T
    assert st is not None and st["steps"] == round(result.duration / STEP)
    assert st["saturated_steps"] == 0 and st["qp_failed_steps"] == 0, st
    assert run.mpc_steps is not None and len(run.mpc_steps["t"]) == st["steps"]


def test_the_engine_stays_in_the_box(result):
    """Where the plan overshoots the box (z, near its end), the MPC holds the engine's
    platform inside; feedforward + PD follows the plan out."""
    top = result.robot.params.workspace.upper[0]
    opts = TrackingOptions(step=STEP, mpc=MPCOptions())
    run = track(result, opts, "MPC", controller="mpc")
    plan_over = run.eta_ref[:, 0].max() - top
    assert plan_over > BOX_ENGINE_TOL, f"the plan should overshoot z's bound ({plan_over:.3g})"
    over = run.eta[:, 0].max() - top
    ff = track(result, opts, "FF+PD")
    ff_over = ff.eta[:, 0].max() - top
    print(f"\nz above the box: plan {plan_over:.3g} m, MPC {over:.3g} m, FF+PD {ff_over:.3g} m")
    assert over <= BOX_ENGINE_TOL, f"the engine's z left the box by {over:.3g} m"
    assert over <= BOX_SHARE * plan_over, f"MPC {over:.3g} m out of the box, plan {plan_over:.3g}"
    assert ff_over > BOX_SHARE * plan_over, "FF+PD should follow the plan out of the box"


def test_cli_track_mpc(result, tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["track", str(result.directory), "--out", str(out), "--mpc", "--no-compare",
            "--step", str(STEP), "--payload", "20", "--f-limit", "300", "--kick-mm", "0.1",
            "--kick-deg", "0.1"]  # fmt: skip
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["runs"]) == {"ff_pd", "mpc"}
    run = summary["runs"]["mpc"]
    assert run["controller"] == "mpc" and run["mpc"]["f_max_N"] == [300.0] * 3
    assert set(run["mpc"]["step_time_s"]) == {"p50", "p99", "max"}
    assert "start kick" in summary["mismatch"] and summary["mpc_over_ff_pd_error_ratio"]
    steps = read_csv(out / "mpc_steps.csv")
    assert len(steps["t"]) == run["mpc"]["steps"]
    st = run["mpc"]
    assert st["closed_form_steps"] + st["warm_steps"] + st["qp_steps"] == st["steps"]
    assert np.abs(np.column_stack([steps[f"f{i}"] for i in (1, 2, 3)])).max() <= 300.0
    for name in ("tracking.png", "tracking_mpc.csv", "tracking_ff_pd.csv"):
        assert (out / name).exists(), f"pmplan track --mpc did not write {name}"
    text = capsys.readouterr().out
    assert "MPC: " in text and "step time p50" in text
    bad = argv[:3] + [str(tmp_path / "bad"), "--mpc", "--horizon", "0"]
    assert main(bad) == 2, "a horizon of 0 must be an error"
    cfg = tmp_path / "mpc.toml"
    cfg.write_text("[mpc]\nsample_time_s = 7e-4\n")  # not a multiple of the 1 ms step
    assert main(bad[:4] + ["--step", str(STEP), "--config", str(cfg)]) == 2
    assert "sample_time" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()


def _mismatch(robot: pmplan.Robot) -> Mismatch:
    return Mismatch(payload=0.2, viscous=VISCOUS, coulomb=COULOMB, f_limit=F_LIMIT,
                    kick=kick(robot))  # fmt: skip


def _check_halved(runs, what: str) -> dict[str, float]:
    ratio = mpc_ratio(runs)
    assert ratio is not None, "no MPC or FF+PD run"
    print(f"\n{what}: MPC / FF+PD {ratio}")
    for key in ("q_error_settled", "eta_error_settled", "q_error_rms", "eta_error_rms"):
        assert ratio[key] <= MPC_RATIO_TOL, f"{what}: MPC / FF+PD {key} = {ratio[key]:.3g}"
    mpc_run = runs["mpc"]
    assert not mpc_run.failed, mpc_run.findings
    assert np.abs(mpc_run.f_given).max() <= F_LIMIT, "a command beyond the force limit"
    assert mpc_run.mpc["saturated_steps"] == 0, mpc_run.mpc
    return ratio


@pytest.mark.slow
def test_mpc_halves_the_ff_pd_error_under_mismatch(tmp_path):
    """Issue 20's target on paper_min_peak_force: +20 % payload, viscous and Coulomb rail
    friction, a 0.1 mm / 0.1 deg start kick, 400 N drives: the MPC's settled and RMS
    errors are at most half of feedforward + PD's in the same run."""
    d = tmp_path / "r"
    assert main(["solve", str(ROOT / "problems/paper_min_peak_force.toml"), "--out", str(d),
                 "--quiet"]) == 0  # fmt: skip
    res = pmplan.load_result(d)
    opts = TrackingOptions(mismatch=_mismatch(res.robot), mpc=MPCOptions())
    runs = {"ff_pd": track(res, opts, "FF+PD"), "mpc": track(res, opts, "MPC", "mpc")}
    _check_halved(runs, "paper_min_peak_force")
    st = runs["mpc"].mpc
    print(f"MPC steps {st['steps']}, QP {st['qp_steps']}, step time {st['step_time_s']}")


@pytest.mark.slow
def test_mpc_keeps_a_binding_force_limit(tmp_path):
    """With +20 % payload the plan needs up to about 300 N: at F_BINDING the limit binds on
    the way; the MPC's commands never exceed it (no clipping needed), the run finishes."""
    d = tmp_path / "r"
    assert main(["solve", str(ROOT / "problems/paper_min_peak_force.toml"), "--out", str(d),
                 "--quiet"]) == 0  # fmt: skip
    res = pmplan.load_result(d)
    mm = Mismatch(payload=0.2, viscous=VISCOUS, coulomb=COULOMB, f_limit=F_BINDING,
                  kick=kick(res.robot))  # fmt: skip
    run = track(res, TrackingOptions(mismatch=mm, mpc=MPCOptions()), "MPC", "mpc")
    assert not run.failed, run.findings
    assert run.mpc_steps is not None and run.mpc is not None
    f = np.column_stack([run.mpc_steps[f"f{i + 1}"] for i in range(run.m)])
    assert np.abs(f).max() <= F_BINDING, f"a command of {np.abs(f).max():.6g} N"
    at = np.abs(f).max(axis=1) >= F_BINDING - 1e-6
    print(f"\n{F_BINDING} N: {at.sum()} steps at the limit, MPC {run.mpc}")
    assert at.sum() >= 5, "the limit should bind"
    assert run.mpc["saturated_steps"] == 0 and run.mpc["qp_failed_steps"] == 0, run.mpc
    assert any("limit" in x for x in run.findings), run.findings


@pytest.mark.slow
def test_mpc_on_the_3prs(tmp_path):
    res = pmplan.load_result(solve_to(tmp_path, (ROOT / "problems/prs_min_force.toml").read_text()))
    opts = TrackingOptions(mismatch=_mismatch(res.robot), mpc=MPCOptions())
    runs = {"ff_pd": track(res, opts, "FF+PD"), "mpc": track(res, opts, "MPC", "mpc")}
    _check_halved(runs, "prs_min_force")
