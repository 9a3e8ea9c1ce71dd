"""Joint reactions from the declared joints (issue 19, item 3), on the 3-PRS and the
2PUR-PSR, against independent references.

Every body's Newton-Euler equations are rebuilt here in numpy from the model's body
poses (robot.fn.bodies) and twists (robot.fn.twists; on the 3-PRS also from central
differences of the poses), with the reported wrenches: not from the assembled system.
The actuator forces against the NOC model (robot.actuation_forces); the 2PUR-PSR's
generic solve, closed by its compatibility rule, against its closed form (today's code
path: the body-by-body elimination); the 3-PRS at rest against hand statics.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from cli_run import run
from states import load_robot

from pmplan import ConfigError, Robot
from pmplan.analysis.reactions import (
    declared_reaction_expressions,
    declared_reaction_function,
    deformation,
    deformation_point_function,
    joint_reactions,
    reaction_functions,
    solve_reactions,
)
from pmplan.io.csvfile import read_csv
from pmplan.mechanisms.base import BASE

SPACE = 3
N_STATES = 6
#: Two exact computations of the same quantity (rounding only), relative to the largest
#: reaction force [N] (moments: divided by the length scale).
TOL_EXACT = 1e-9
#: Newton-Euler with finite-difference accelerations (O(h^2)), relative, on the 3-PRS's
#: seeded states: measured 6.7e-9 (docs/reactions.md's "7e-9").
TOL_FD_PRS = 2e-8
#: Newton-Euler with exact twists, the free directions and f against the NOC forces,
#: relative: measured 6.2e-15, 2.2e-17 and 1.4e-14 (docs/reactions.md).
TOL_ROUNDOFF = 5e-13
#: The reactions' components along the joints' free directions, relative: measured 2.2e-17.
TOL_FREE = 1e-14
#: The 2PUR-PSR's generic solve against its closed form, relative: measured 1.1e-14 (the
#: wrenches, held at TOL_ROUNDOFF) and 9.1e-12 (the deformation).
TOL_DEFORMATION = 3e-11
#: Time step of the finite differences along eta + eta_d t + eta_dd t^2 / 2 [s].
H_TIME = 1e-4
#: Rates: peak eta_d [SI/s] and eta_dd [SI/s^2] (of trajectory (49)'s size).
SCALE_D = np.array([0.2, 1.3, 1.3])
SCALE_DD = np.array([1.5, 10.0, 10.0])
#: Reciprocal condition number of the scaled J_q below which a pose is skipped.
RCOND_MIN = 1e-3
MACHINES = ("prs", "paper", "physical")


@pytest.fixture(scope="module", params=MACHINES)
def robot(request: pytest.FixtureRequest) -> Robot:
    return load_robot(request.param)


def seeded_states(robot: Robot, n: int, seed: int) -> tuple[np.ndarray, ...]:
    """(eta, eta_d, eta_dd), (n, n_eta) each: poses uniform in the inner 80 % of the
    workspace box, clear of det J_q = 0; normal rates of SCALE_D, SCALE_DD."""
    rng = np.random.default_rng(seed)
    ws = robot.params.workspace
    lo, hi = np.asarray(ws.lower), np.asarray(ws.upper)
    c, h = 0.5 * (lo + hi), 0.4 * (hi - lo)
    scale = robot.mechanism.eta_scale(robot.params)
    out: list[np.ndarray] = []
    while len(out) < n:
        eta = c + rng.uniform(-1, 1, lo.shape) * h
        J = np.asarray(robot.fn.maps(eta=eta, eta_d=np.zeros_like(eta))["J_q"]) * scale
        if 1.0 / np.linalg.cond(J) > RCOND_MIN:
            out.append(eta)
    m = len(out)
    return np.array(out), rng.normal(size=(m, 3)) * SCALE_D, rng.normal(size=(m, 3)) * SCALE_DD


def _pose_values(robot: Robot, eta: np.ndarray) -> tuple[dict, dict, dict, dict]:
    """(com, frames, points, axes) at eta: name -> array, from robot.fn.bodies and the
    pose's named axes."""
    mech, params = robot.mechanism, robot.params
    b = {k: np.asarray(v) for k, v in robot.fn.bodies(eta=eta).items()}
    names, pts = mech.body_names(params), mech.point_names(params)
    com = {n: b["com"][:, k] for k, n in enumerate(names)}
    frames = {n: b["frames"][:, SPACE * k : SPACE * (k + 1)] for k, n in enumerate(names)}
    points = {p: b["points"][:, k] for k, p in enumerate(pts)}
    sym = ca.SX.sym("eta", mech.n)
    axes_sx = mech.pose(sym, params).axes
    fa = ca.Function("axes", [sym], list(axes_sx.values()))
    axes = {k: np.asarray(v).ravel() for k, v in zip(axes_sx, fa(eta), strict=True)}
    return com, frames, points, axes


def _motion(robot: Robot, eta, eta_d, eta_dd, fd: bool) -> dict[str, tuple]:
    """Body -> (a_com, omega, alpha) (3,) each: robot.fn.twists, or central differences of
    the body poses along eta(t) = eta + eta_d t + eta_dd t^2 / 2 (fd)."""
    names = robot.mechanism.body_names(robot.params)
    if not fd:
        tw = {
            k: np.asarray(v)
            for k, v in robot.fn.twists(eta=eta, eta_d=eta_d, eta_dd=eta_dd).items()
        }
        return {
            n: (tw["t_d"][:SPACE, k], tw["t"][SPACE:, k], tw["t_d"][SPACE:, k])
            for k, n in enumerate(names)
        }
    h = H_TIME
    poses = [_pose_values(robot, eta + eta_d * s + eta_dd * s * s / 2)[:2] for s in (-h, 0, h)]
    out = {}
    for n in names:
        c = [p[0][n] for p in poses]
        R = [p[1][n] for p in poses]
        a = (c[2] - 2 * c[1] + c[0]) / h**2
        Rd, Rdd = (R[2] - R[0]) / (2 * h), (R[2] - 2 * R[1] + R[0]) / h**2

        def vee(S: np.ndarray) -> np.ndarray:
            return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])

        omega = vee(Rd @ R[1].T)
        # d/dt (Rd R^T) = Rdd R^T + Rd Rd^T; its skew part is skew(alpha)
        alpha = vee(Rdd @ R[1].T + Rd @ Rd.T)
        out[n] = (a, omega, alpha)
    return out


def _inertia(I: object) -> np.ndarray:
    a = np.asarray(ca.DM(I) if isinstance(I, ca.SX | ca.DM) else I, dtype=float)
    return np.diag(a.ravel()) if a.size == SPACE else a


def ne_residual(robot: Robot, eta, eta_d, eta_dd, W: dict, f, fd: bool = False) -> float:
    """Largest Newton-Euler residual of all bodies with the reported wrenches W (declared
    joint name -> (6,), moment about the joint's point) and forces f (m,), relative to
    the largest reaction force (moments over the length scale)."""
    mech, params = robot.mechanism, robot.params
    com, frames, points, axes = _pose_values(robot, eta)
    motion = _motion(robot, eta, eta_d, eta_dd, fd)
    grav = np.array([0.0, 0.0, -params.g])
    L = float(mech.length_scale(params))
    net = {b.name: [np.zeros(3), np.zeros(3)] for b in mech.bodies(params)}
    for j in mech.joints(params):
        F, M = W[j.name][:3].copy(), W[j.name][3:].copy()
        if j.actuator is not None:
            F = F + f[j.actuator] * axes[j.axes[0]]
        for body, s in ((j.body_b, 1.0), (j.body_a, -1.0)):
            if body != BASE:
                net[body][0] += s * F
                net[body][1] += s * (M + np.cross(points[j.point] - com[body], F))
    res = []
    for b in mech.bodies(params):
        a, om, al = motion[b.name]
        I = frames[b.name] @ _inertia(b.inertia) @ frames[b.name].T
        res.append(net[b.name][0] - float(b.mass) * (a - grav))
        res.append((net[b.name][1] - I @ al - np.cross(om, I @ om)) / L)
    scale = max(np.abs(w[:3]).max() for w in W.values())
    return float(np.abs(np.concatenate(res)).max() / scale)


def free_direction_components(robot: Robot, eta, W: dict) -> float:
    """Largest component of the reported wrenches along each joint's free directions
    (P: force along the axis; R: moment along the axis; U: moment perpendicular to
    a1 x a2; S: moment), relative to the largest reaction force."""
    _, _, _, axes = _pose_values(robot, eta)
    L = float(robot.mechanism.length_scale(robot.params))
    worst = 0.0
    for j in robot.mechanism.joints(robot.params):
        F, M = W[j.name][:3], W[j.name][3:] / L
        if j.type == "P":
            v = [F @ axes[j.axes[0]]]
        elif j.type == "R":
            v = [M @ axes[j.axes[0]]]
        elif j.type == "U":
            n = np.cross(axes[j.axes[0]], axes[j.axes[1]])
            n /= np.linalg.norm(n)
            v = list(M - (M @ n) * n)
        else:
            v = list(M)
        worst = max(worst, float(np.abs(v).max()))
    return worst / max(np.abs(w[:3]).max() for w in W.values())


def declared_solution(
    robot: Robot, eta, eta_d, eta_dd, form: str | None
) -> tuple[dict, np.ndarray]:
    """(W by declared joint name, f) of the generic solve (the rule's form, if any)."""
    fn = declared_reaction_function(robot, form)
    out = fn(eta=eta, eta_d=eta_d, eta_dd=eta_dd)
    Wm = np.asarray(out["W"])
    names = [j.name for j in robot.mechanism.joints(robot.params)]
    return {n: Wm[:, k] for k, n in enumerate(names)}, np.asarray(out["f"]).ravel()


def _forms(robot: Robot) -> list[str | None]:
    rule = robot.mechanism.compatibility_rule(robot.params)
    return [None] if rule is None else list(rule.forms)


def test_newton_euler_closes_on_every_body(robot: Robot) -> None:
    """Exact twists: residual <= TOL_ROUNDOFF of the largest reaction, every state and form;
    zero along every joint's free directions."""
    eta, eta_d, eta_dd = seeded_states(robot, N_STATES, seed=3)
    for form in _forms(robot):
        for k in range(len(eta)):
            W, f = declared_solution(robot, eta[k], eta_d[k], eta_dd[k], form)
            r = ne_residual(robot, eta[k], eta_d[k], eta_dd[k], W, f)
            assert r <= TOL_ROUNDOFF, f"{robot.params.name} {form}: NE residual {r:.2e}, state {k}"
            z = free_direction_components(robot, eta[k], W)
            assert z <= TOL_FREE, f"{robot.params.name} {form}: free component {z:.2e}"


def test_newton_euler_closes_with_fd_accelerations_prs() -> None:
    """The 3-PRS's reactions balance accelerations differenced from the poses (not from
    robot.fn.twists), to the differences' O(h^2)."""
    robot = load_robot("prs")
    eta, eta_d, eta_dd = seeded_states(robot, 3, seed=5)
    for k in range(len(eta)):
        R = solve_reactions(robot, eta[k], eta_d[k], eta_dd[k])
        r = ne_residual(robot, eta[k], eta_d[k], eta_dd[k], R.wrenches, R.f, fd=True)
        assert r <= TOL_FD_PRS, f"3-PRS: NE residual {r:.2e} with FD accelerations, state {k}"


def test_actuator_forces_equal_noc_model(robot: Robot) -> None:
    """f from Newton-Euler (the shipped path and the generic solve) == the NOC forces."""
    eta, eta_d, eta_dd = seeded_states(robot, N_STATES, seed=7)
    f_noc = robot.actuation_forces(eta, eta_d, eta_dd)
    scale = np.abs(f_noc).max()
    for form in _forms(robot):
        f = solve_reactions(robot, eta, eta_d, eta_dd, form).f
        err = np.abs(f - f_noc).max() / scale
        assert err <= TOL_ROUNDOFF, f"{robot.params.name} {form}: f vs NOC {err:.2e}"
        f_gen = np.array(
            [declared_solution(robot, *s, form)[1] for s in zip(eta, eta_d, eta_dd, strict=True)]
        )
        err = np.abs(f_gen - f_noc).max() / scale
        assert err <= TOL_ROUNDOFF, f"{robot.params.name} {form}: generic f vs NOC {err:.2e}"


@pytest.mark.parametrize("preset", ("paper", "physical"))
@pytest.mark.parametrize("form", ("paper", "energy"))
def test_pur_psr_generic_solve_equals_closed_form(preset: str, form: str) -> None:
    """The 2PUR-PSR's reactions unchanged: the declared joints' solve closed by its rule
    equals today's closed form (joints by position: P_i, U_i / S3, R_i <-> P_i, A_i, B_i;
    P_i's moment there about slider i's mass centre, through which the closed form's f_i
    acts; the declaration's f_i acts through A_i), deformation included."""
    robot = load_robot(preset)
    eta, eta_d, eta_dd = seeded_states(robot, N_STATES, seed=11)
    ref = solve_reactions(robot, eta, eta_d, eta_dd, form)
    fn = declared_reaction_function(robot, form)
    joints = robot.mechanism.joints(robot.params)
    names = list(ref.wrenches)
    L = float(robot.mechanism.length_scale(robot.params))
    for k in range(len(eta)):
        out = {
            n: np.asarray(v) for n, v in fn(eta=eta[k], eta_d=eta_d[k], eta_dd=eta_dd[k]).items()
        }
        com, _, points, axes = _pose_values(robot, eta[k])
        scale = max(np.abs(ref.wrenches[n][k, :3]).max() for n in names)
        for c, (j, legacy) in enumerate(zip(joints, names, strict=True)):
            w = out["W"][:, c].copy()
            if j.type == "P":  # about the slider's mass centre, f_i acting through it
                F = w[:3] + out["f"].ravel()[j.actuator] * axes[j.axes[0]]
                w[3:] += np.cross(points[j.point] - com[j.body_b], F)
            err = np.abs(w - ref.wrenches[legacy][k]) / np.r_[1, 1, 1, L, L, L] / scale
            assert err.max() <= TOL_ROUNDOFF, f"{preset} {form} {legacy}: {err.max():.2e}, #{k}"
        for key in ("deflection", "twist"):
            a, b = out[key].ravel(), getattr(ref.deformation, key)[k]
            err = np.abs(a - b).max() / np.abs(b).max()
            assert err <= TOL_DEFORMATION, f"{preset} {form} {key}: {err:.2e}, state {k}"


def test_system_sizes_and_rank() -> None:
    """3-PRS: 39 reaction components + 3 forces = 42 = 7 x 6 equations, regular (unique);
    2PUR-PSR: 41 + 3 = 44 unknowns, 42 equations of rank 42 (two redundant)."""
    for name, shape, nullity in (("prs", (42, 42), 0), ("paper", (42, 44), 2)):
        robot = load_robot(name)
        eta, eta_d, eta_dd = seeded_states(robot, 3, seed=13)
        ne = reaction_functions(robot).newton_euler
        for k in range(len(eta)):
            A = np.asarray(ne(eta[k], eta_d[k], eta_dd[k])[0])
            s = np.linalg.svd(A, compute_uv=False)
            rank = int((s > 1e-9 * s[0]).sum())
            assert A.shape == shape, f"{name}: system {A.shape}, expected {shape}"
            assert shape[1] - rank == nullity, f"{name}: rank {rank} of {A.shape}, state {k}"


def test_prs_at_rest_hand_statics() -> None:
    """The 3-PRS at rest: the actuators carry the total weight (the P joints transmit no
    vertical force); at eta = (z, 0, 0) each S joint carries a third of the platform's
    weight vertically, each R joint that plus the leg's, each actuator that plus the
    slider's; the check values of docs/mechanisms.md."""
    robot = load_robot("prs")
    p, g = robot.params, robot.params.g
    zero = np.zeros(3)
    weight = g * sum(float(b.mass) for b in robot.mechanism.bodies(p))
    eta, _, _ = seeded_states(robot, 4, seed=17)
    for e in eta:
        R = solve_reactions(robot, e, zero, zero)
        err = abs(R.f.sum() - weight) / weight
        assert err <= TOL_EXACT, f"sum f {R.f.sum():.9g} N vs weight {weight:.9g} N at {e}"
        for i in (1, 2, 3):
            assert abs(R.wrenches[f"P{i}"][2]) <= TOL_EXACT * weight, "P transmits F_z"
    R = solve_reactions(robot, [0.40, 0.0, 0.0], zero, zero)
    m_p, m_l, m_s = p.platform.mass, p.leg_body.mass, p.slider.mass
    for i in (1, 2, 3):
        for joint, expect in ((f"S{i}", m_p / 3), (f"R{i}", m_p / 3 + m_l)):
            got = R.wrenches[joint][2]
            assert abs(got - expect * g) <= TOL_EXACT * weight, f"{joint} F_z {got} N"
        assert abs(R.f[i - 1] - (m_p / 3 + m_l + m_s) * g) <= TOL_EXACT * weight, f"f{i}"
    f_static = solve_reactions(robot, [0.40, 0.20, -0.10], zero, zero).f
    np.testing.assert_allclose(
        f_static, [22.9779, 21.6172, 23.0939], rtol=1e-5, err_msg="static check values"
    )


def test_joint_reactions_on_every_mechanism_and_errors() -> None:
    """joint_reactions names the declared joints on the 3-PRS; a compatibility or a
    deformation request on it is a one-line ConfigError naming the mechanism."""
    robot = load_robot("prs")
    eta, eta_d, eta_dd = seeded_states(robot, 4, seed=19)
    W = joint_reactions(robot, eta, eta_d, eta_dd)
    assert list(W) == [j.name for j in robot.mechanism.joints(robot.params)]
    assert all(w.shape == (4, 6) for w in W.values()), "wrench shapes"
    for call in (
        lambda: joint_reactions(robot, eta, eta_d, eta_dd, "energy"),
        lambda: deformation(robot, eta, eta_d, eta_dd),
        lambda: deformation_point_function(robot),
    ):
        with pytest.raises(ConfigError, match="3-PRS is not over-constrained") as exc:
            call()
        assert "\n" not in str(exc.value), "not one line"
    with pytest.raises(ValueError, match="eta_d"):
        joint_reactions(robot, eta[0], np.zeros(4), eta_dd[0])


def test_symbolic_expressions_equal_the_function() -> None:
    """declared_reaction_expressions (SX, for code generation) == the QR-solved Function."""
    robot = load_robot("prs")
    e, ed, edd = (ca.SX.sym(s, 3) for s in ("eta", "eta_d", "eta_dd"))
    ex = declared_reaction_expressions(robot, e, ed, edd)
    sx = ca.Function("r", [e, ed, edd], [ex["W"], ex["f"]])
    eta, eta_d, eta_dd = seeded_states(robot, 2, seed=23)
    fn = declared_reaction_function(robot)
    for k in range(len(eta)):
        a = sx(eta[k], eta_d[k], eta_dd[k])
        b = fn(eta=eta[k], eta_d=eta_d[k], eta_dd=eta_dd[k])
        scale = np.abs(np.asarray(b["W"])).max()
        err = np.abs(np.asarray(a[0]) - np.asarray(b["W"])).max() / scale
        assert err <= TOL_EXACT, f"SX vs QR solve: {err:.2e}"


def test_cli_reactions_prs_writes_columns_named_from_the_joints(tmp_path, capsys) -> None:
    """pmplan reactions --robot prs: reactions.csv with f1..f3 and P1_Fx..S3_Mz equal to
    joint_reactions, reactions.png, summary.json; no deformation outputs."""
    out = tmp_path / "r"
    run(["reactions", "--robot", "prs", "--samples", "21", "--out", out], capsys).check()
    assert {p.name for p in out.iterdir()} == {"reactions.csv", "reactions.png", "summary.json"}
    cols = read_csv(out / "reactions.csv")
    robot = load_robot("prs")
    joints = [j.name for j in robot.mechanism.joints(robot.params)]
    axes = ("Fx", "Fy", "Fz", "Mx", "My", "Mz")
    expected = [f"{j}_{a}" for j in joints for a in axes]
    assert [c for c in cols if "_" in c and c.split("_")[0] in joints] == expected
    assert not any(c.startswith(("deflection", "twist", "compat")) for c in cols)
    eta = np.column_stack([cols[n] for n in robot.mechanism.eta_names])
    eta_d = np.column_stack([cols[n + "_d"] for n in robot.mechanism.eta_names])
    eta_dd = np.column_stack([cols[n + "_dd"] for n in robot.mechanism.eta_names])
    W = joint_reactions(robot, eta, eta_d, eta_dd)
    np.testing.assert_allclose(
        np.column_stack([cols[f"S2_{a}"] for a in axes]), W["S2"], rtol=1e-12, atol=1e-12,
        err_msg="CSV S2 wrench vs joint_reactions",
    )  # fmt: skip
    bad = run(
        ["reactions", "--robot", "prs", "--compatibility", "paper", "--out", tmp_path / "b"], capsys
    )
    bad.check(bad_input=True)
    assert "3-PRS is not over-constrained" in bad.err, bad.err
    assert not (tmp_path / "b").exists(), "nothing written on bad input"
