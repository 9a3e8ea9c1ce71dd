"""The drawing of the 3-PRS, built from its declaration: the drawn points are the model's
(robot.inverse_kinematics(eta).points) and satisfy the conventions of docs/mechanisms.md
(vertical rails at 120 deg through r_base e_r,i, |B_i - A_i| = leg, R axes e_t,i, the
spherical joints at P + r_platform R e_r,i), which define the mechanism independently of
the code; `pmplan show` and `pmplan animate` run on `--robot prs`.
"""

from __future__ import annotations

import itertools
import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from cli_run import leftovers, run  # noqa: E402
from PIL import Image  # noqa: E402

from pmplan import Robot  # noqa: E402
from pmplan.io.csvfile import write_csv  # noqa: E402
from pmplan.model.geometry import mechanism_geometries, mechanism_geometry  # noqa: E402
from pmplan.motion.trajectory import Trajectory  # noqa: E402
from pmplan.plotting import animation  # noqa: E402
from pmplan.plotting.drawing import MM, draw_mechanism, update_mechanism  # noqa: E402

#: positions that the drawing copies from the model [m]
TOL_POS = 1e-12
#: docs/mechanisms.md's conditions evaluated on the drawn points [m]
TOL_CLOSURE = 1e-10
#: artists hold mm (float round trip) [mm]
TOL_ARTIST = 1e-9
#: rails at alpha_i = 90 deg + 120 deg (i - 1) (docs/mechanisms.md)
ALPHAS = tuple(math.pi / 2 + 2 * math.pi / 3 * i for i in range(3))
N_POSES = 10


@pytest.fixture(scope="module")
def robot() -> Robot:
    return Robot.preset("prs")


def prs_poses(robot: Robot, n: int, seed: int) -> np.ndarray:
    """(n, 3) seeded poses uniform in the 3-PRS's workspace box (all reachable)."""
    ws = robot.params.workspace
    poses = np.random.default_rng(seed).uniform(ws.lower, ws.upper, (n, 3))
    robot.check_poses(poses)
    return poses


def rot(theta: float, phi: float, psi: float) -> np.ndarray:
    """R_Y(theta) R_X(phi) R_Z(psi) (docs/mechanisms.md)."""
    ct, st, cp, sp, cs, ss = (math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi),
                              math.cos(psi), math.sin(psi))  # fmt: skip
    Ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    Rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    Rz = np.array([[cs, -ss, 0], [ss, cs, 0], [0, 0, 1]])
    return Ry @ Rx @ Rz


def test_drawn_joint_points_are_the_models(robot):
    poses = prs_poses(robot, N_POSES, seed=21)
    for eta, geom in zip(poses, mechanism_geometries(robot, poses), strict=True):
        pose = robot.inverse_kinematics(eta)
        msg = f"3-PRS at eta = {eta}"
        assert set(geom.points) == set(pose.points), msg
        for name, p in pose.points.items():
            np.testing.assert_allclose(geom.points[name], p, atol=TOL_POS, err_msg=f"{name}, {msg}")
        for j in geom.joints:
            np.testing.assert_allclose(
                j.position, pose.points[j.point], atol=TOL_POS, err_msg=f"joint {j.name}, {msg}"
            )
        for i in range(3):
            np.testing.assert_allclose(
                geom.links[i], [pose.points[f"A{i + 1}"], pose.points[f"B{i + 1}"]], atol=TOL_POS
            )
        assert sorted(map(tuple, geom.platform)) == sorted(
            tuple(pose.points[f"B{i}"]) for i in (1, 2, 3)
        ), f"the platform polygon is not B1, B2, B3, {msg}"
        np.testing.assert_allclose(geom.centre, pose.position, atol=TOL_POS, err_msg=msg)
        np.testing.assert_allclose(geom.frame, pose.rotation, atol=TOL_POS, err_msg=msg)
        np.testing.assert_allclose(geom.q, pose.q, atol=TOL_POS, err_msg=msg)
        assert geom.parasitic_by_name == pytest.approx(pose.parasitic, abs=TOL_POS), msg


def test_drawing_satisfies_the_3prs_conventions(robot):
    """Independently of the code: docs/mechanisms.md's geometry on the drawn points."""
    p = robot.params
    for eta in prs_poses(robot, N_POSES, seed=22):
        geom = mechanism_geometry(robot, eta, f=robot.static_forces(eta))
        z, th, ph = eta
        psi = math.atan2(math.sin(th) * math.sin(ph), math.cos(th) + math.cos(ph))
        R = rot(th, ph, psi)
        msg = f"3-PRS at eta = {eta}"
        np.testing.assert_allclose(geom.frame, R, atol=TOL_CLOSURE, err_msg=f"R, {msg}")
        P = geom.centre
        assert abs(P[2] - z) < TOL_CLOSURE, msg
        np.testing.assert_allclose(geom.parasitic, [[0, 0, z], P], atol=TOL_POS, err_msg=msg)
        joints = {j.name: j for j in geom.joints}
        assert {j.kind for j in geom.joints} == {"P", "R", "S"}, msg
        assert len(geom.rails) == 3 and len(geom.sliders) == 3 and len(geom.links) == 3, msg
        for i, a in enumerate(ALPHAS):
            e_r = np.array([math.cos(a), math.sin(a), 0.0])
            e_t = np.array([-math.sin(a), math.cos(a), 0.0])
            A, B = geom.links[i]
            np.testing.assert_allclose(A, p.r_base * e_r + [0, 0, geom.q[i]], atol=TOL_CLOSURE)
            np.testing.assert_allclose(B, P + p.r_platform * R @ e_r, atol=TOL_CLOSURE)
            assert abs(np.linalg.norm(B - A) - p.leg) < TOL_CLOSURE, f"leg {i + 1}, {msg}"
            assert B[2] > A[2], f"slider {i + 1} above its spherical joint, {msg}"
            assert abs(e_t @ B) < TOL_CLOSURE, f"leg {i + 1} out of its rail's plane, {msg}"
            # the rail: vertical through r_base e_r,i, from the base plane up, holding A_i
            lo, hi = geom.rails[i]
            np.testing.assert_allclose(lo, p.r_base * e_r, atol=TOL_CLOSURE, err_msg="rail foot")
            np.testing.assert_allclose(hi[:2], p.r_base * e_r[:2], atol=TOL_CLOSURE)
            assert lo[2] < A[2] < hi[2], f"slider {i + 1} beyond its drawn rail, {msg}"
            np.testing.assert_allclose(joints[f"P{i + 1}"].axes, [[0, 0, 1]], atol=TOL_POS)
            np.testing.assert_allclose(joints[f"R{i + 1}"].axes, [e_t], atol=TOL_CLOSURE)
            assert abs(e_t @ (B - A)) < TOL_CLOSURE, f"R axis {i + 1} not normal to its leg"
            assert joints[f"S{i + 1}"].axes.shape == (0, 3), "S joint has no axis"
            np.testing.assert_allclose(geom.sliders[i].mean(axis=0), A, atol=TOL_CLOSURE)
        # forces along +Z at A_i, the largest leg / 2 long, proportional to |f|
        assert geom.force_arrows is not None and geom.f is not None
        d = geom.force_arrows[:, 1] - geom.force_arrows[:, 0]
        np.testing.assert_allclose(geom.force_arrows[:, 0], geom.links[:, 0], atol=TOL_POS)
        np.testing.assert_allclose(d[:, :2], 0.0, atol=TOL_CLOSURE, err_msg="arrows not along Z")
        np.testing.assert_allclose(np.sign(d[:, 2]), np.sign(geom.f), err_msg="arrow sign")
        lengths = np.linalg.norm(d, axis=1)
        assert abs(lengths.max() - 0.5 * p.leg) < TOL_CLOSURE, "largest arrow is not leg / 2"
        np.testing.assert_allclose(lengths / lengths.max(), np.abs(geom.f) / np.abs(geom.f).max())


def test_workspace_edges_are_platform_points_of_the_box(robot):
    ws = robot.params.workspace
    geom = mechanism_geometry(robot, ws.centre)
    assert geom.workspace.shape[0] == 12 and np.all(np.isfinite(geom.workspace))
    corners = np.array(list(itertools.product(*zip(ws.lower, ws.upper, strict=True))), float)
    ends = geom.workspace[:, [0, -1]].reshape(-1, 3)
    for eta in corners:
        P = robot.inverse_kinematics(eta).position
        assert np.min(np.linalg.norm(ends - P, axis=1)) < TOL_POS, f"corner {eta} not drawn"
    # docs/drawing.md: on its edges |x| <= 4.4 mm, |y| <= 2.2 mm (one unit of the last digit)
    for axis, stated in ((0, 4.4e-3), (1, 2.2e-3)):
        extent = float(np.abs(geom.workspace[..., axis]).max())
        assert abs(extent - stated) <= 1e-4, f"edges reach |{'xy'[axis]}| = {extent:.4g} m"


def test_artists_and_their_update(robot):
    """The artists hold the geometry; moved to other poses they equal fresh drawings."""
    poses = prs_poses(robot, 3, seed=23)
    geoms = mechanism_geometries(robot, poses, f=robot.static_forces(poses))
    fig = plt.figure()
    try:
        ax, ax_fresh = (fig.add_subplot(1, 2, k, projection="3d") for k in (1, 2))
        art = draw_mechanism(ax, geoms[0])
        assert len(art["joints"]) == 6 and len(art["joint_axes"]) == 3, "3 R + 3 S, R axes"
        texts = {t.get_text() for t in art["texts"]}
        assert {f"f1 = {geoms[0].f[0]:.1f} N", "R A1", "S B3"} <= texts, texts
        assert "psi = " in art["pose_text"][0].get_text()
        for k in (1, 2):
            update_mechanism(ax, art, geoms[k])
            ax_fresh.cla()
            fresh = draw_mechanism(ax_fresh, geoms[k])
            for part in ("links", "joint_axes", "frame"):
                for a, b in zip(art[part], fresh[part], strict=True):
                    np.testing.assert_allclose(
                        np.array(a.get_data_3d()), np.array(b.get_data_3d()), atol=TOL_ARTIST,
                        err_msg=f"pose {k}: {part} not moved",
                    )  # fmt: skip
            for line, link in zip(art["links"], geoms[k].links, strict=True):
                np.testing.assert_allclose(
                    np.array(line.get_data_3d()).T, MM * link, atol=TOL_ARTIST
                )
            assert art["pose_text"][0].get_text() == fresh["pose_text"][0].get_text()
    finally:
        plt.close(fig)


def test_show_draws_the_3prs(tmp_path, capsys):
    out = tmp_path / "prs.png"
    r = run(["show", "--robot", "prs", "--pose", "0.40,0.2,-0.1", "--out", out], capsys).check()
    assert r.status == 0
    with Image.open(out) as im:
        assert im.format == "PNG"
    # docs/mechanisms.md's check values at this pose
    assert "q = 107.09 / 140.61 / 105.12 mm" in r.out, r.out
    assert "x = 0.999 mm, y = 0.737 mm, psi = -0.575 deg" in r.out, r.out
    assert "static f = 22.98 / 21.62 / 23.09 N" in r.out, r.out
    for pose, words in (("0.40,0.2", "--pose"), ("0.4,0,1.5707963", "singular")):
        bad = tmp_path / "bad.png"
        r = run(["show", "--robot", "prs", "--pose", pose, "--out", bad], capsys)
        r.check(bad_input=True)
        assert words in r.error_lines[0], f"{pose}: {r.error_lines}"
        assert not bad.exists(), f"{pose}: output written"


def test_animate_the_3prs(robot, tmp_path, capsys):
    t = np.linspace(0.0, 0.5, 26)
    s = np.sin(2 * np.pi * t / 0.5)
    c = np.cos(2 * np.pi * t / 0.5) * (2 * np.pi / 0.5)
    eta = np.column_stack([0.40 + 0.02 * s, 0.15 * s, -0.1 * s])
    amp = np.array([0.02, 0.15, -0.1])
    eta_d = c[:, None] * amp
    eta_dd = -((2 * np.pi / 0.5) ** 2) * s[:, None] * amp
    traj = Trajectory(t=t, eta=eta, eta_d=eta_d, eta_dd=eta_dd)
    csv = tmp_path / "trajectory.csv"
    write_csv(csv, {**traj.columns(), **robot.motion_columns(eta, eta_d, eta_dd)})
    out = tmp_path / "prs.gif"
    argv = ["animate", csv, "--robot", "prs", "--out", out, "--fps", "10", "--dpi", "40"]
    r = run(argv, capsys).check()
    assert r.status == 0
    expected = animation.frame_times(0.0, 0.5, fps=10, speed=1.0).size
    with Image.open(out) as im:
        assert im.n_frames == expected == 6, f"{im.n_frames} frames, expected {expected}"
    assert "forces from the CSV's f1..f3" in r.out, r.out
    assert not leftovers(tmp_path)
