"""Dynamic manipulability (pmplan.analysis.dme) against independent computations.

Independent route (no DME code): M~ from central differences of robot.actuation_forces
in eta_dd (f is affine in eta_dd, so the differences are exact up to rounding) and of
the actuator coordinates of robot.inverse_kinematics; J~ from central differences of
the platform pose (P_m and R_p) of robot.inverse_kinematics; singular values by numpy.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import replace

import numpy as np
import pytest

from pmplan import Robot, SingularPoseError, UnreachablePoseError
from pmplan.analysis import dme
from pmplan.cli import main
from pmplan.mechanisms.pur_psr.params import PhysicalConsistencyWarning

ROBOTS = ("paper", "physical")
#: step of the central differences of the pose [m, rad]
FD_STEP = 1e-6
#: relative agreement of the indices and singular values with the finite-difference route
RTOL_FD = 1e-6
#: the same for w, sigma, M~ and J~ at the poses of test_indices_match_finite_differences:
#: measured 2.2e-10 (w), 1.8e-10 (sigma), 6.4e-10 (M~), 4.6e-10 (J~) (docs/dme.md's figures)
RTOL_FD_INDICES = 2e-9
#: numpy pinv cut-off for the finite-difference J~_R (its third singular value is FD noise)
PINV_RCOND = 1e-7
#: the third singular value of J~_R relative to the first (exact rank 2)
RANK_TOL = 1e-12
#: mirror symmetry of the maps (relative; loosest near the singularity at z = 20 mm)
SYM_RTOL = 1e-7
N_POSES = 6


@pytest.fixture(scope="module", params=ROBOTS)
def robot(request) -> Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        return Robot.preset(request.param)


def random_poses(robot: Robot, n: int, seed: int) -> np.ndarray:
    """Poses inside the workspace, on the home side of the parallel singularity."""
    rng = np.random.default_rng(seed)
    ws = robot.params.workspace
    out = []
    while len(out) < n:
        eta = rng.uniform(ws.lower, ws.upper)
        status = dme.evaluate_points(robot, eta[None, :])["status"][0]
        if status == dme.STATUS_OK:
            out.append(eta)
    return np.array(out)


def fd_jacobian(fun, eta: np.ndarray, h: float = FD_STEP) -> np.ndarray:
    cols = []
    for j in range(3):
        e = np.zeros(3)
        e[j] = h
        cols.append((np.asarray(fun(eta + e)) - np.asarray(fun(eta - e))) / (2 * h))
    return np.stack(cols, axis=-1)


def independent_dme(robot: Robot, eta: np.ndarray) -> dict[str, np.ndarray]:
    """M~, J~ and the singular values from the public model API and numpy only."""
    J_q = fd_jacobian(lambda e: robot.inverse_kinematics(e).q, eta)
    J_P = fd_jacobian(lambda e: robot.inverse_kinematics(e).position, eta)
    dR = fd_jacobian(lambda e: robot.inverse_kinematics(e).rotation, eta)  # (3, 3, 3)
    R = robot.inverse_kinematics(eta).rotation
    J_W = np.zeros((3, 3))
    for j in range(3):
        W = dR[:, :, j] @ R.T
        J_W[:, j] = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
    z3 = np.zeros(3)
    dfd = np.column_stack(
        [
            (robot.actuation_forces(eta, z3, e) - robot.actuation_forces(eta, z3, -e)) / 2.0
            for e in np.eye(3)
        ]
    )  # df/deta_dd at eta_d = 0, exact (affine); = M~ J_q
    J_q_inv = np.linalg.inv(J_q)
    M_t = dfd @ J_q_inv
    J_t = np.vstack([J_P, J_W]) @ J_q_inv
    A_T = M_t @ np.linalg.pinv(J_t[:3])
    A_R = M_t @ np.linalg.pinv(J_t[3:], rcond=PINV_RCOND)
    s_T = np.linalg.svd(A_T, compute_uv=False)
    s_R = np.linalg.svd(A_R, compute_uv=False)
    return {"M_tilde": M_t, "J_tilde": J_t, "sigma_T": s_T, "sigma_R": s_R[:2], "J_q": J_q}


def test_indices_match_finite_differences(robot):
    for k, eta in enumerate(random_poses(robot, N_POSES, seed=4)):
        ref = independent_dme(robot, eta)
        w_T, w_R = dme.dme_indices(robot, eta)
        el = dme.dme_ellipsoids(robot, eta)
        msg = f"{robot.params.name} pose {k} eta={eta}"
        np.testing.assert_allclose(
            el.M_tilde,
            ref["M_tilde"],
            rtol=RTOL_FD_INDICES,
            atol=RTOL_FD_INDICES * np.abs(ref["M_tilde"]).max(),
            err_msg=f"M~ vs finite differences of the actuator forces, {msg}",
        )
        np.testing.assert_allclose(
            el.J_tilde,
            ref["J_tilde"],
            rtol=RTOL_FD_INDICES,
            atol=RTOL_FD_INDICES * np.abs(ref["J_tilde"]).max(),
            err_msg=f"J~ vs finite differences of the platform pose, {msg}",
        )
        np.testing.assert_allclose(
            el.sigma_T, ref["sigma_T"], rtol=RTOL_FD_INDICES, err_msg=f"sigma_T, {msg}"
        )
        np.testing.assert_allclose(
            el.sigma_R, ref["sigma_R"], rtol=RTOL_FD_INDICES, err_msg=f"sigma_R, {msg}"
        )
        w_T_ref = ref["sigma_T"][-1] / ref["sigma_T"][0]
        w_R_ref = ref["sigma_R"][1] / ref["sigma_R"][0]
        np.testing.assert_allclose(w_T, w_T_ref, rtol=RTOL_FD_INDICES, err_msg=f"w_T, {msg}")
        np.testing.assert_allclose(w_R, w_R_ref, rtol=RTOL_FD_INDICES, err_msg=f"w_R, {msg}")
        assert el.w_T == w_T and el.w_R == w_R, f"dme_ellipsoids and dme_indices differ, {msg}"


def test_translational_ellipsoid_is_the_forward_dynamics_image(robot):
    """Semi-axes of the translational DME = platform accelerations from |f~| = 1 N.

    Independent of M~ and J~: a = K_pT M_eta^-1 J_q^T (f - f_static) at rest, from
    differences of robot.forward_dynamics in f (affine) and of the platform position.
    """
    for k, eta in enumerate(random_poses(robot, 3, seed=5)):
        z3 = np.zeros(3)
        B = np.column_stack(
            [
                (robot.forward_dynamics(eta, z3, e) - robot.forward_dynamics(eta, z3, -e)) / 2.0
                for e in np.eye(3)
            ]
        )  # d eta_dd / d f
        J_P = fd_jacobian(lambda e: robot.inverse_kinematics(e).position, eta)
        U, s, _ = np.linalg.svd(J_P @ B)  # platform acceleration per unit force, descending
        el = dme.dme_ellipsoids(robot, eta)
        msg = f"{robot.params.name} pose {k} eta={eta}"
        np.testing.assert_allclose(el.semi_axes_T, s, rtol=RTOL_FD, err_msg=f"semi-axes, {msg}")
        cosines = np.abs(np.sum(el.directions_T * U, axis=0))
        np.testing.assert_allclose(cosines, 1.0, atol=1e-5, err_msg=f"axis directions, {msg}")


def test_indices_in_unit_interval_and_rotation_rank_two(robot):
    poses = random_poses(robot, 20, seed=6)
    w_T, w_R = dme.dme_indices(robot, poses)
    assert np.all((w_T > 0) & (w_T <= 1)), f"{robot.params.name}: w_T outside (0, 1]: {w_T}"
    assert np.all((w_R > 0) & (w_R <= 1)), f"{robot.params.name}: w_R outside (0, 1]: {w_R}"
    rng = np.random.default_rng(7)
    for eta in poses:
        el = dme.dme_ellipsoids(robot, eta)
        s = np.linalg.svd(el.J_tilde[3:], compute_uv=False)
        assert s[2] < RANK_TOL * s[0], f"J~_R not of rank 2 at {eta}: singular values {s}"
        omega = el.J_tilde[3:] @ rng.normal(size=3)
        np.testing.assert_allclose(
            omega[2],
            -np.tan(eta[1]) * omega[0],
            atol=1e-12 * np.abs(omega).max(),
            err_msg=f"omega_z != -tan(theta) omega_x at {eta}",
        )
        n = np.array([np.sin(eta[1]), 0.0, np.cos(eta[1])])
        assert abs(el.normal_R @ n - 1) < 1e-12, f"normal_R {el.normal_R} at {eta}"
        assert np.linalg.norm(el.A_R @ n) < 1e-10 * np.linalg.norm(el.A_R), "A_R n != 0"
        assert abs(el.directions_R.T @ n).max() < 1e-10, "rotational axes leave the plane"


def test_map_rotational_rank_two_everywhere(robot):
    """Over a whole map: the numpy singular values of A_R have a zero third one."""
    m = dme.dme_map(robot, nz=5, ntheta=7, nphi=7)
    Z, TH, PH = np.meshgrid(m.z, m.theta, m.phi, indexing="ij")
    pts = np.column_stack([Z.ravel(), TH.ravel(), PH.ravel()])
    out = dme.dme_functions(robot).dme_matrices(pts.T)
    n = pts.shape[0]
    A_R = np.asarray(out[3]).reshape(3, n, 3).transpose(1, 0, 2)
    s = np.linalg.svd(A_R, compute_uv=False)
    assert np.all(s[:, 2] < RANK_TOL * s[:, 0]), (
        f"A_R of rank 3: max ratio {np.max(s[:, 2] / s[:, 0])}"
    )
    np.testing.assert_allclose(
        m.w_R.ravel(),
        s[:, 1] / s[:, 0],
        rtol=1e-9,
        err_msg="closed-form w_R vs numpy SVD on the map",
    )


def test_map_agrees_with_pointwise_and_is_mirror_symmetric(robot):
    """Chunked, padded batches give the pointwise values; w(z, theta, phi) = w(z, theta, -phi)
    (limbs 1 and 2 are mirror images in the XZ plane)."""
    m = dme.dme_map(robot, nz=3, ntheta=5, nphi=7, chunk=8)
    Z, TH, PH = np.meshgrid(m.z, m.theta, m.phi, indexing="ij")
    pts = np.column_stack([Z.ravel(), TH.ravel(), PH.ravel()])
    ok = m.status.ravel() == dme.STATUS_OK
    w_T, w_R = dme.dme_indices(robot, pts[ok])
    np.testing.assert_allclose(m.w_T.compressed(), w_T, rtol=1e-12, err_msg="map vs pointwise w_T")
    np.testing.assert_allclose(m.w_R.compressed(), w_R, rtol=1e-12, err_msg="map vs pointwise w_R")
    for name, w in (("w_T", m.w_T), ("w_R", m.w_R)):
        np.testing.assert_allclose(
            w, w[:, :, ::-1], rtol=SYM_RTOL, err_msg=f"{name} not symmetric in phi"
        )


def test_global_indices_are_area_means(robot):
    """w_G(z) = integral of w over the valid part of the square / its area (trapezoidal)."""
    m = dme.dme_map(robot, nz=3, ntheta=9, nphi=11)
    assert m.counts()["beyond_singularity"] > 0, "the z = 20 mm corner should be masked"

    def integral(a):
        return np.trapezoid(np.trapezoid(a, m.phi, axis=1), m.theta)

    square = (m.theta[-1] - m.theta[0]) * (m.phi[-1] - m.phi[0])
    for k in range(m.z.size):
        valid = (m.status[k] == dme.STATUS_OK).astype(float)
        np.testing.assert_allclose(m.valid_fraction[k], integral(valid) / square, rtol=1e-12)
        for wg, w in ((m.w_GT, m.w_T), (m.w_GR, m.w_R)):
            expect = integral(w[k].filled(0.0)) / integral(valid)
            np.testing.assert_allclose(wg[k], expect, rtol=1e-12, err_msg=f"z = {m.z[k]}")


def test_bad_grid_points_are_reported_not_valued(robot):
    """Unreachable (z > l3 at home), singular (a link at its reach limit, and det J_q = 0)
    and beyond-singularity points are masked, agree with Robot.check_poses, and hold no NaN."""
    l3 = robot.params.geometry.l3
    th_sing = 0.15193876715904686  # det J_q = 0 at z = 0.02 m, phi = 0.175 rad (root of det)
    pts = np.array(
        [
            [0.05, 0.0, 0.0],  # ok
            [l3 + 1e-3, 0.0, 0.0],  # unreachable: links 1, 2 too short
            [np.sqrt(l3**2 - 0.0), 0.0, 0.0],  # links 1 and 2 vertical: reach limit
            [0.02, th_sing, 0.175],  # parallel singularity
            [0.02, 0.175, 0.175],  # beyond it (det J_q of the other sign)
            [np.nan, 0.0, 0.0],  # not a number
        ]
    )
    res = dme.evaluate_points(robot, pts)
    expected = [
        dme.STATUS_OK,
        dme.STATUS_UNREACHABLE,
        dme.STATUS_SINGULAR,
        dme.STATUS_SINGULAR,
        dme.STATUS_BEYOND_SINGULARITY,
        dme.STATUS_UNREACHABLE,
    ]
    assert res["status"].tolist() == expected, f"status {res['status'].tolist()} != {expected}"
    for key, v in res.items():
        assert np.all(np.isfinite(v)), f"{key} holds NaN or inf: {v}"
    assert np.all(res["w_T"][1:4] == 0) and np.all(res["w_R"][1:4] == 0)
    with pytest.raises(UnreachablePoseError):
        dme.dme_indices(robot, pts[1])
    for k in (2, 3):
        with pytest.raises(SingularPoseError):
            dme.dme_indices(robot, pts[k])
        with pytest.raises(SingularPoseError):
            robot.check_poses(pts[k])
    robot.check_poses(pts[4])  # a valid pose of the model, on the other side


def test_map_status_agrees_with_check_poses(robot):
    """Over a grid reaching beyond the workspace, ok/unreachable/singular match Robot.check_poses.

    Besides: at z = 0 every pose is singular for the DME (J~_T has rank 2 there: the
    parasitic x = z tan(theta) and y no longer follow theta and phi independently)."""
    m = dme.dme_map(
        robot, z=np.linspace(0.0, 0.1, 6), theta=np.linspace(-0.6, 0.6, 5), phi=[-0.5, 0.0, 0.5]
    )
    counts = m.counts()
    assert counts["unreachable"] > 0 and counts["ok"] > 0, f"grid does not test masks: {counts}"
    Z, TH, PH = np.meshgrid(m.z, m.theta, m.phi, indexing="ij")
    grid = np.column_stack([Z.ravel(), TH.ravel(), PH.ravel()])
    for eta, st in zip(grid, m.status.ravel(), strict=True):
        try:
            robot.check_poses(eta)
            expect = (dme.STATUS_OK, dme.STATUS_BEYOND_SINGULARITY)
            if eta[0] == 0.0:
                expect = (dme.STATUS_SINGULAR,)
        except UnreachablePoseError:
            expect = (dme.STATUS_UNREACHABLE,)
        except SingularPoseError:
            expect = (dme.STATUS_SINGULAR,)
        assert st in expect, f"eta {eta}: map status {st}, check_poses says {expect}"
    assert not np.any(np.isnan(m.w_T.data)) and not np.any(np.isnan(m.w_R.data))
    assert np.all(m.w_T.data[m.status != 0] == 0)


def test_height_with_no_valid_point_has_no_mean(robot):
    m = dme.dme_map(robot, z=[0.05, 0.2], ntheta=3, nphi=3)
    assert m.counts()["unreachable"] == 9
    assert np.ma.getmaskarray(m.w_GT).tolist() == [False, True]
    assert m.valid_fraction.tolist() == [1.0, 0.0]


def test_npz_round_trip_and_csv(robot, tmp_path):
    m = dme.dme_map(robot, z=[0.05, 0.2], ntheta=3, nphi=3)
    dme.save_dme_map(tmp_path / "m.npz", m)
    back = dme.load_dme_map(tmp_path / "m.npz")
    for key in ("z", "theta", "phi", "status", "valid_fraction"):
        np.testing.assert_array_equal(getattr(back, key), getattr(m, key), err_msg=key)
    for key in ("w_T", "w_R", "w_GT", "w_GR", "det_Jq", "w_R_proj", "w_GR_proj"):
        a, b = getattr(back, key), getattr(m, key)
        np.testing.assert_array_equal(np.ma.getmaskarray(a), np.ma.getmaskarray(b), err_msg=key)
        np.testing.assert_array_equal(a.filled(-1), b.filled(-1), err_msg=key)
    dme.write_map_csv(tmp_path / "m.csv", m)
    lines = (tmp_path / "m.csv").read_text().splitlines()
    assert lines[0] == "z,theta,phi,status,w_T,w_R" and len(lines) == 19
    bad = [ln for ln in lines[1:] if ",unreachable," in ln]
    assert len(bad) == 9 and all(ln.endswith("unreachable,,") for ln in bad)


def test_functions_cached_per_robot(robot):
    assert dme.dme_functions(robot) is dme.dme_functions(robot)


def test_cli_writes_documented_files(tmp_path):
    out = tmp_path / "dme"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        rc = main(["dme", "--nz", "3", "--ntheta", "5", "--nphi", "5", "--csv", "--out", str(out)])
    assert rc == 0
    names = {p.name for p in out.iterdir()}
    expected = {"dme_map.npz", "dme_global.csv", "dme_map.csv", "dme_maps.png", "dme_global.png"}
    assert expected | {"summary.json"} <= names, names
    summary = json.loads((out / "summary.json").read_text())
    assert sum(summary["points"].values()) == 75
    assert main(["dme", "--nz", "0", "--out", str(tmp_path / "x")]) == 2


def test_jit_compiled_batches_match_the_virtual_machine(robot):
    """The C-compiled batch Function (used for large grids) gives the same numbers."""
    pts = random_poses(robot, 16, seed=8)
    vm = dme.evaluate_points(robot, pts, jit=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # no compiler: falls back to the VM, still equal
        jit = dme.evaluate_points(robot, pts, jit=True)
    for key in ("w_T", "w_R", "w_R_proj", "sigma_T", "sigma_R", "status"):
        np.testing.assert_allclose(jit[key], vm[key], rtol=1e-12, err_msg=f"JIT vs VM: {key}")


def test_indices_invariant_under_uniform_mass_scaling(robot):
    """Every mass and inertia times 3: M~ triples, the singular values with it, w does not move."""
    p = robot.params
    bodies = {n: getattr(p, n) for n in ("slider", "link12", "link3", "platform")}
    heavy = Robot(
        p.with_changes(
            **{
                n: replace(b, mass=3 * b.mass, inertia=tuple(3 * i for i in b.inertia))
                for n, b in bodies.items()
            }
        )
    )
    for eta in random_poses(robot, 4, seed=9):
        a, b = dme.dme_ellipsoids(robot, eta), dme.dme_ellipsoids(heavy, eta)
        np.testing.assert_allclose(b.sigma_T, 3 * a.sigma_T, rtol=1e-10, err_msg=f"sigma_T {eta}")
        np.testing.assert_allclose(b.sigma_R, 3 * a.sigma_R, rtol=1e-10, err_msg=f"sigma_R {eta}")
        np.testing.assert_allclose([b.w_T, b.w_R], [a.w_T, a.w_R], rtol=1e-10, err_msg=f"w {eta}")


def test_det_jq_changes_sign_only_where_points_are_beyond(robot):
    """The map's det J_q has the workspace centre's sign exactly at the non-beyond points."""
    m = dme.dme_map(robot, nz=3, ntheta=9, nphi=9)
    ref = np.sign(robot.inverse_kinematics(robot.params.workspace.centre).det_Jq)
    beyond = m.status == dme.STATUS_BEYOND_SINGULARITY
    assert np.any(beyond), "the z = 20 mm corner should be beyond the singularity"
    np.testing.assert_array_equal(np.sign(m.det_Jq.data) != ref, beyond)


def test_projected_rotational_index_is_the_forward_dynamics_image(robot):
    """w_R_proj = sigma_2 / sigma_1 of the angular accelerations from unit forces
    (robot.forward_dynamics and the platform rotation, by differences), and differs from
    the paper's split (47) by more than the tolerance somewhere (they are not the same)."""
    poses = random_poses(robot, 4, seed=10)
    res = dme.evaluate_points(robot, poses)
    z3 = np.zeros(3)
    gaps = []
    for k, eta in enumerate(poses):
        B = np.column_stack(
            [
                (robot.forward_dynamics(eta, z3, e) - robot.forward_dynamics(eta, z3, -e)) / 2.0
                for e in np.eye(3)
            ]
        )
        dR = fd_jacobian(lambda e: robot.inverse_kinematics(e).rotation, eta)
        R = robot.inverse_kinematics(eta).rotation
        J_W = np.zeros((3, 3))
        for j in range(3):
            W = dR[:, :, j] @ R.T
            J_W[:, j] = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
        s = np.linalg.svd(J_W @ B, compute_uv=False)
        np.testing.assert_allclose(
            res["w_R_proj"][k], s[1] / s[0], rtol=RTOL_FD, err_msg=f"w_R_proj at {eta}"
        )
        gaps.append(abs(res["w_R_proj"][k] - res["w_R"][k]))
    assert max(gaps) > 1e-3, f"projection and split (47) coincide: {gaps}"


# ------------------------------------------------------- docs/dme.md's figures
#: Mirror asymmetry max |w(theta, phi) - w(theta, -phi)| over the full grid: measured
#: 2.2e-14 (w_T), 1.2e-10 (w_R) on the paper preset (docs/dme.md: "2e-14", "1e-10").
ASYM_W_T = 1e-13
ASYM_W_R = 5e-10
#: |correlation| of w with |q1| within one height, every height (measured <= 0.04).
CORR_WITHIN_HEIGHT = 0.05
DEG = np.pi / 180.0


def _stated(value: float, stated: str, what: str) -> None:
    """value within one unit of the last digit of the figure as docs/dme.md writes it."""
    unit = 10.0 ** -(len(stated.split(".")[1]) if "." in stated else 0)
    assert abs(value - float(stated)) <= unit, f"{what}: recomputed {value:.6g}, stated {stated}"


def _quiet(name: str) -> Robot:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PhysicalConsistencyWarning)
        return Robot.preset(name)


@pytest.mark.slow
def test_full_grid_figures_of_dme_md():
    """docs/dme.md's figures of the 61 x 41 x 41 maps (paper, physical, prs presets) and of
    the paper preset's grid extended above 80 mm."""
    paper, physical = _quiet("paper"), _quiet("physical")
    m = dme.dme_map(paper)
    mm = 1e3 * m.z

    def k(z_mm: float) -> int:
        return int(np.argmin(np.abs(mm - z_mm)))

    c = len(m.phi) // 2  # phi = 0; theta index 0 is -10 deg (the box edge, 0.175 rad)
    for got, stated, what in (
        (m.w_R[k(40), 0, [0, c, -1]], ("0.229", "0.383", "0.229"), "w_R along phi, 40 mm"),
        (m.w_R[k(40), [0, len(m.theta) // 2, -1], c], ("0.383", "0.279", "0.153"), "w_R, theta"),
        (m.w_R[k(80), 0, [0, c, -1]], ("0.632", "0.580", "0.632"), "w_R along phi, 80 mm"),
        (m.w_R_proj[k(40), 0, [0, c, -1]], ("0.623", "0.807", "0.623"), "w_R_proj, 40 mm"),
    ):
        for v, st in zip(got, stated, strict=True):
            _stated(float(v), st, what)
    for kz in range(k(20), k(70) + 1):  # w_R peaks on phi = 0 along phi, 20-70 mm
        assert np.ma.argmax(m.w_R[kz, 0]) == c, f"w_R at {mm[kz]:.0f} mm peaks off phi = 0"
    assert np.ma.argmax(m.w_T[k(40)]) // len(m.phi) == 0, "w_T largest off theta = -10 deg"
    assert np.ma.argmax(m.w_R[k(40)]) // len(m.phi) == 0, "w_R largest off theta = -10 deg"
    for z_mm in (60, 70, 80):
        th = m.theta[np.ma.argmax(m.w_T[k(z_mm), :, c])]
        assert -0.5 * DEG <= th <= 9.5 * DEG, f"w_T at {z_mm} mm peaks at {th / DEG:.1f} deg"
    asym_T = float(np.ma.abs(m.w_T - m.w_T[:, :, ::-1]).max())
    asym_R = float(np.ma.abs(m.w_R - m.w_R[:, :, ::-1]).max())
    assert asym_T < ASYM_W_T and asym_R < ASYM_W_R, f"mirror asymmetry {asym_T}, {asym_R}"
    kT, kR, kP = (int(np.ma.argmax(w)) for w in (m.w_GT, m.w_GR, m.w_GR_proj))
    _stated(mm[kT], "67", "height of the w_GT maximum [mm]")
    _stated(float(m.w_GT[kT]), "0.514", "w_GT maximum")
    _stated(float(m.w_GT[k(80)]), "0.428", "w_GT at 80 mm")
    assert np.all(np.diff(m.w_GR) > 0), "w_GR not rising monotonically over [20, 80] mm"
    _stated(float(m.w_GR[k(20)]), "0.085", "w_GR at 20 mm")
    _stated(float(m.w_GR[k(80)]), "0.553", "w_GR at 80 mm")
    _stated(mm[kP], "68", "height of the w_GR_proj maximum [mm]")
    _stated(float(m.w_GR_proj[kP]), "0.668", "w_GR_proj maximum")
    _stated(float(m.w_GR_proj[k(80)]), "0.644", "w_GR_proj at 80 mm")
    _stated(float(m.w_GR_proj[k(50)]), "0.63", "w_GR_proj at 50 mm")
    _stated(float(m.w_GR[k(50)]), "0.34", "w_GR at 50 mm")
    assert abs(float(m.w_T.min()) - 1.7e-3) <= 0.1e-3, f"smallest w_T {m.w_T.min():.3g}"
    # the parallel singularity: 32 points beyond it, at z = 20, 21 mm, theta >= 9 deg,
    # |phi| >= 7.5 deg; valid fractions 0.990 and 0.998
    beyond = np.argwhere(m.status == dme.STATUS_BEYOND_SINGULARITY)
    assert len(beyond) == 32, f"{len(beyond)} points beyond the singularity, stated 32"
    assert set(np.round(mm[beyond[:, 0]]).astype(int)) == {20, 21}, "beyond: heights"
    assert m.theta[beyond[:, 1]].min() >= 9 * DEG, "beyond: theta below 9 deg"
    assert np.abs(m.phi[beyond[:, 2]]).min() >= 7.5 * DEG, "beyond: |phi| below 7.5 deg"
    _stated(100 * len(beyond) / m.status.size, "0.03", "share of the box beyond [%]")
    _stated(float(m.valid_fraction[k(20)]), "0.990", "valid fraction at 20 mm")
    _stated(float(m.valid_fraction[k(21)]), "0.998", "valid fraction at 21 mm")
    # mean |q1| over heights against w_G; within one height
    Z, TH, PH = np.meshgrid(m.z, m.theta, m.phi, indexing="ij")
    q = np.asarray(paper.fn.ik(eta=np.vstack([Z.ravel(), TH.ravel(), PH.ravel()]))["q"])
    q1 = np.ma.array(np.abs(q[0]).reshape(Z.shape), mask=np.ma.getmaskarray(m.w_T))
    mean_q1 = q1.mean(axis=(1, 2))
    _stated(1e3 * float(mean_q1[k(20)]), "117.5", "mean |q1| at 20 mm [mm]")
    _stated(1e3 * float(mean_q1[k(80)]), "69.6", "mean |q1| at 80 mm [mm]")
    _stated(float(np.corrcoef(mean_q1, m.w_GR)[0, 1]), "-0.95", "corr(|q1|, w_GR) over z")
    _stated(float(np.corrcoef(mean_q1, m.w_GT)[0, 1]), "-0.80", "corr(|q1|, w_GT) over z")
    for kz in range(len(m.z)):
        for w in (m.w_T, m.w_R):
            r = float(np.ma.corrcoef(q1[kz].ravel(), w[kz].ravel())[0, 1])
            assert abs(r) < CORR_WITHIN_HEIGHT, f"corr(|q1|, w) = {r:.3g} at {mm[kz]:.0f} mm"
    # extended above 80 mm: w_GR peaks at 85 mm (0.578), 12 % unreachable there, from 83.5 mm
    e = dme.dme_map(paper, z=np.arange(0.0800, 0.0901, 0.0005))
    ke = int(np.ma.argmax(e.w_GR))
    _stated(1e3 * e.z[ke], "85", "height of the w_GR maximum, extended grid [mm]")
    _stated(float(e.w_GR[ke]), "0.578", "w_GR maximum, extended grid")
    _stated(100 * (1 - e.valid_fraction[ke]), "12", "unreachable share at 85 mm [%]")
    first = int(np.argmax(e.valid_fraction < 1))
    _stated(1e3 * e.z[first], "83.5", "lowest height with unreachable points [mm]")
    # the physical preset
    p = dme.dme_map(physical)
    _stated(1e3 * p.z[int(np.ma.argmax(p.w_GT))], "52", "physical: height of max w_GT")
    _stated(float(p.w_GT.max()), "0.459", "physical: w_GT maximum")
    assert int(np.ma.argmax(p.w_GR)) == len(p.z) - 1, "physical: w_GR not largest at 80 mm"
    _stated(1e3 * p.z[int(np.ma.argmax(p.w_GR_proj))], "34", "physical: max w_GR_proj")
    _stated(float(p.w_GR[k(20)]), "0.339", "physical: w_GR at 20 mm")
    _stated(float(p.w_GR_proj[k(50)]), "0.72", "physical: w_GR_proj at 50 mm")
    _stated(float(p.w_GR[k(50)]), "0.48", "physical: w_GR at 50 mm")
    assert abs(float(p.w_T.min()) - 2.6e-5) <= 0.1e-5, f"physical: smallest w_T {p.w_T.min()}"
    # the 3-PRS over its box
    r = dme.dme_map(_quiet("prs"))
    counts = [int(np.sum(r.status == s)) for s in range(4)]
    assert counts == [102480, 0, 61, 0], f"3-PRS statuses ok/unreachable/singular/beyond {counts}"
    for w, lo, hi in ((r.w_T, "0.0135", "0.349"), (r.w_R, "0.970", "0.998")):
        _stated(float(w.min()), lo, "3-PRS: smallest index")
        _stated(float(w.max()), hi, "3-PRS: largest index")
    _stated(float(r.w_R_proj.min()), "0.964", "3-PRS: smallest w_R_proj")
    _stated(float(r.w_R_proj.max()), "0.998", "3-PRS: largest w_R_proj")
    for w, st in ((r.w_GT, "0.1985"), (r.w_GR, "0.9811"), (r.w_GR_proj, "0.9798")):
        assert float(w.max() - w.min()) < 1e-9, "3-PRS: a global index depends on z"
        _stated(float(w.mean()), st, "3-PRS: global index")
    corners = r.w_T[:, [0, -1]][:, :, [0, -1]]
    _stated(float(corners.min()), "0.35", "3-PRS: w_T at the box's corners")


@pytest.mark.slow
def test_parameter_study_table_of_dme_md():
    """docs/dme.md's parameter study (notebooks/03_dme.ipynb): one parameter at a time,
    13 x 11 x 11 grid, mean over z of w_GT, w_GR, heights of their maxima, masked points."""
    base = _quiet("paper").params
    table = {  # variant: (mean w_GT, z* [mm], mean w_GR, z* [mm], masked points)
        "paper": ("0.380", "65", "0.330", "80", 4),
        "l1 0.85": ("0.393", "65", "0.344", "80", 4),
        "l1 1.15": ("0.367", "70", "0.318", "80", 4),
        "l2 0.85": ("0.373", "65", "0.327", "80", 2),
        "l2 1.15": ("0.387", "70", "0.332", "80", 4),
        "l3 0.85": ("0.376", "60", "0.360", "70", 219),
        "l3 1.15": ("0.345", "70", "0.269", "80", 4),
        "l4 0.85": ("0.346", "60", "0.303", "80", 74),
        "l4 1.15": ("0.388", "70", "0.343", "80", 8),
        "platform 2": ("0.444", "65", "0.368", "80", 4),
        "platform 5": ("0.398", "65", "0.340", "80", 4),
        "platform 20": ("0.371", "65", "0.324", "80", 4),
    }
    for variant, (gt, zt, gr, zr, masked) in table.items():
        name, _, value = variant.partition(" ")
        params = base
        if name.startswith("l"):
            geometry = replace(base.geometry, **{name: getattr(base.geometry, name) * float(value)})
            params = base.with_changes(geometry=geometry)
        elif name == "platform":
            params = base.with_changes(platform=replace(base.platform, mass=float(value)))
        m = dme.dme_map(Robot(params), nz=13, ntheta=11, nphi=11)
        _stated(float(m.w_GT.mean()), gt, f"{variant}: mean w_GT")
        _stated(1e3 * m.z[int(np.ma.argmax(m.w_GT))], zt, f"{variant}: z* of w_GT [mm]")
        _stated(float(m.w_GR.mean()), gr, f"{variant}: mean w_GR")
        _stated(1e3 * m.z[int(np.ma.argmax(m.w_GR))], zr, f"{variant}: z* of w_GR [mm]")
        bad = int(np.sum(m.status != dme.STATUS_OK))
        assert bad == masked, f"{variant}: {bad} masked points, stated {masked}"


def test_singular_surface_figures_of_dme_md():
    """Where det J_q = 0 crosses the paper's box (docs/dme.md): theta at z = 20 mm for
    |phi| = 0.175 rad (the box edge), 8.6 deg, 7.45 deg; at z = 21.5 mm; clear at 22 mm."""
    from scipy.optimize import brentq

    paper = _quiet("paper")

    def det(z: float, theta: float, phi: float) -> float:
        return float(paper.fn.ik(eta=np.array([z, theta, phi]))["det_Jq"])

    ref = np.sign(det(*paper.params.workspace.centre))
    for z, phi, stated in (
        (0.020, 0.175, "8.71"),
        (0.020, 8.6 * DEG, "9.36"),
        (0.020, 7.45 * DEG, "9.88"),
        (0.0215, 0.175, "9.72"),
    ):
        theta = brentq(lambda th, z=z, phi=phi: det(z, th, phi), 0.10, 0.175, xtol=1e-12)
        _stated(theta / DEG, stated, f"det J_q = 0 at z = {z} m, |phi| = {phi:.4g} rad [deg]")
    assert np.sign(det(0.022, 0.175, 0.175)) == ref, "det J_q changes sign at z = 22 mm"
