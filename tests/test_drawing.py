"""The 3-D drawing and the animations: the data given to the artists, not pixels.

The drawn points are checked against docs/model.md's conditions (which define the mechanism
independently of the code) and against the model's Pose, at seeded poses; the artists'
own data are read back; an animation of a short trajectory has the expected frames.
"""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from PIL import Image  # noqa: E402
from states import load_robot, random_poses  # noqa: E402

from pmplan.cli import main  # noqa: E402
from pmplan.io.csvfile import write_csv  # noqa: E402
from pmplan.model.geometry import (  # noqa: E402
    mechanism_geometries,
    mechanism_geometry,
    workspace_edges,
)
from pmplan.motion.trajectory import paper_trajectory  # noqa: E402
from pmplan.plotting import animation  # noqa: E402
from pmplan.plotting.drawing import MM, draw_mechanism  # noqa: E402

#: positions that the drawing copies from the model [m]
TOL_POS = 1e-12
#: docs/model.md's closure conditions, evaluated on the drawn points [m]
TOL_CLOSURE = 1e-10
#: artists hold mm (float round trip) [mm]
TOL_ARTIST = 1e-9
#: docs/model.md: the joint at each point (U at A1, A2, S at A3, R at B1..B3)
JOINT_KINDS = {"A1": "U", "A2": "U", "A3": "S", "B1": "R", "B2": "R", "B3": "R"}


@pytest.fixture(scope="module")
def robot():
    return load_robot("paper")


def rot(theta: float, phi: float) -> np.ndarray:
    """R_Y(theta) R_X(phi) (docs/model.md)."""
    ct, st, cp, sp = math.cos(theta), math.sin(theta), math.cos(phi), math.sin(phi)
    Ry = np.array([[ct, 0, st], [0, 1, 0], [-st, 0, ct]])
    Rx = np.array([[1, 0, 0], [0, cp, -sp], [0, sp, cp]])
    return Ry @ Rx


def test_drawn_points_satisfy_model_md_and_equal_the_pose(robot):
    g = robot.params.geometry
    poses = random_poses(robot, 12, seed=15)
    geoms = mechanism_geometries(robot, poses)
    for eta, geom in zip(poses, geoms, strict=True):
        z, th, ph = eta
        pose = robot.inverse_kinematics(eta)
        A = geom.links[:, 0]
        B = geom.links[:, 1]
        for i, name in enumerate(("A1", "A2", "A3")):
            np.testing.assert_allclose(A[i], pose.points[name], atol=TOL_POS, err_msg=name)
            np.testing.assert_allclose(B[i], pose.points[f"B{i + 1}"], atol=TOL_POS)
        np.testing.assert_allclose(geom.centre, pose.position, atol=TOL_POS, err_msg="P_m")
        # docs/model.md, independently of the code
        R = rot(th, ph)
        u, v = R[:, 0], R[:, 1]
        P = geom.centre
        np.testing.assert_allclose(geom.frame, R, atol=TOL_CLOSURE, err_msg="frame != R_Y R_X")
        assert abs(P[2] - z) < TOL_CLOSURE and abs(P[0] - z * math.tan(th)) < TOL_CLOSURE
        for ref, got in ((P + g.l1 * v, B[0]), (P - g.l1 * v, B[1]), (P + g.l2 * u, B[2])):
            np.testing.assert_allclose(got, ref, atol=TOL_CLOSURE, err_msg=f"B at {eta}")
        assert np.allclose(A[0][[0, 2]], 0) and np.allclose(A[1][[0, 2]], 0), "A1, A2 off rail Y"
        assert np.allclose(A[2][[1, 2]], 0), "A3 off rail X"
        for i, length in enumerate((g.l3, g.l3, g.l4)):
            assert abs(np.linalg.norm(B[i] - A[i]) - length) < TOL_CLOSURE, f"link {i + 1}"
        assert abs(u @ (A[0] - P)) < TOL_CLOSURE and abs(u @ (A[1] - P)) < TOL_CLOSURE
        assert abs(v @ (A[2] - P)) < TOL_CLOSURE, "v . (A3 - P_m) != 0 (eq. 4)"
        # the platform triangle and the parasitic offset
        np.testing.assert_allclose(geom.platform, [B[0], B[2], B[1]], atol=TOL_POS)
        np.testing.assert_allclose(geom.parasitic, [[0, 0, z], P], atol=TOL_POS)
        assert geom.parasitic_xy == (P[0], P[1])


def test_joints_kinds_and_axes(robot):
    r_s = np.asarray(robot.params.slider.com)
    for eta in random_poses(robot, 6, seed=16):
        geom = mechanism_geometry(robot, eta)
        joints = {j.point: j for j in geom.joints if j.kind != "P"}
        assert {n: joints[n].kind for n in JOINT_KINDS} == JOINT_KINDS
        sliders = {j.name: j for j in geom.joints if j.kind == "P"}
        u, v = geom.frame[:, 0], geom.frame[:, 1]
        for n in ("A1", "A2"):
            np.testing.assert_allclose(joints[n].axes, [[0, 1, 0], u], atol=TOL_POS, err_msg=n)
        assert joints["A3"].axes.shape == (0, 3), "S joint has no axis"
        for n, axis in (("B1", u), ("B2", u), ("B3", v)):
            np.testing.assert_allclose(joints[n].axes, [axis], atol=TOL_POS, err_msg=n)
            i = int(n[1]) - 1
            link = geom.links[i, 1] - geom.links[i, 0]
            assert abs(axis @ link) < TOL_CLOSURE, f"R axis of {n} not normal to its link"
        for i in range(3):
            p = sliders[f"P{i + 1}"]
            assert p.kind == "P"
            np.testing.assert_allclose(p.position, geom.links[i, 0], atol=TOL_POS)
            # the slider box sits at the slider's mass centre A_i + r_S; A_i lies on its rail
            np.testing.assert_allclose(
                geom.sliders[i].mean(axis=0), geom.links[i, 0] + r_s, atol=TOL_CLOSURE
            )
            lo, hi = geom.rails[i]
            s = (geom.links[i, 0] - lo) @ (hi - lo) / ((hi - lo) @ (hi - lo))
            assert 0.0 < s < 1.0, f"slider {i + 1} beyond its drawn rail (s = {s})"


def test_workspace_edges_are_platform_centres_of_the_box_corners(robot):
    ws = robot.params.workspace
    edges = workspace_edges(robot)
    ends = np.concatenate([edges[:, 0], edges[:, -1]])
    corners = np.array([[a, b, c] for a in ws.z for b in ws.theta for c in ws.phi], dtype=float)
    P = np.asarray(robot.fn.ik(corners.T)[1]).T
    for p in P:
        d = np.min(np.linalg.norm(ends - p, axis=1))
        assert d < TOL_POS, f"box corner's P_m {p} is no edge end (nearest {d:.3g} m)"
    assert np.all(np.isfinite(edges)), "the paper's box is reachable everywhere"


def test_force_arrows_scale_along_the_rails(robot):
    eta = np.array([0.04, 0.05, -0.08])
    f = robot.static_forces(eta)
    geom = mechanism_geometry(robot, eta, f=f)
    assert geom.force_arrows is not None
    d = geom.force_arrows[:, 1] - geom.force_arrows[:, 0]
    lengths = np.linalg.norm(d, axis=1)
    l3 = robot.params.geometry.l3
    assert abs(lengths.max() - 0.5 * l3) < TOL_CLOSURE, "largest arrow is not l3 / 2"
    np.testing.assert_allclose(lengths / lengths.max(), np.abs(f) / np.abs(f).max(), rtol=1e-12)
    rails = np.array([[0, 1, 0], [0, 1, 0], [1, 0, 0]])
    np.testing.assert_allclose(np.sign(np.sum(d * rails, axis=1)), np.sign(f), err_msg="sign")


def test_artists_hold_the_geometry(robot):
    eta = random_poses(robot, 1, seed=17)[0]
    geom = mechanism_geometry(robot, eta, f=robot.static_forces(eta))
    fig = plt.figure()
    try:
        ax = fig.add_subplot(projection="3d")
        art = draw_mechanism(ax, geom)
        for line, link in zip(art["links"], geom.links, strict=True):
            np.testing.assert_allclose(
                np.array(line.get_data_3d()).T, MM * link, atol=TOL_ARTIST, err_msg="link"
            )
        joints = [j for j in geom.joints if j.kind != "P"]
        mids = [np.array(seg.get_data_3d()).T.mean(axis=0) for seg in art["joint_axes"]]
        want = [MM * j.position for j in joints for _ in range(len(j.axes))]
        np.testing.assert_allclose(mids, want, atol=TOL_ARTIST, err_msg="joint axes' centres")
        assert len(art["joints"]) == len(joints) == 6
        np.testing.assert_allclose(
            np.array(art["parasitic"][1].get_data_3d()).T, MM * geom.parasitic, atol=TOL_ARTIST
        )
        for line in art["frame"]:
            start = np.array(line.get_data_3d()).T[0]
            np.testing.assert_allclose(start, MM * geom.centre, atol=TOL_ARTIST)
        assert len(art["forces"]) == 3 and len(art["sliders"]) == 3 and len(art["rails"]) == 3
    finally:
        plt.close(fig)


def test_frame_times():
    t = animation.frame_times(0.0, 0.5, fps=20, speed=0.25)
    assert t.size == 41 and t[-1] == 0.5, f"{t.size} frames, last {t[-1]}"
    np.testing.assert_allclose(np.diff(t), 0.25 / 20)
    assert animation.frame_times(0.0, 0.5, fps=25, speed=1.0).size == 13
    with pytest.raises(ValueError):
        animation.frame_times(0.0, 0.5, fps=0, speed=1.0)


def _short_csv(robot, path, n: int = 21) -> None:
    tr = paper_trajectory(n)
    write_csv(path, {**tr.columns(), **robot.motion_columns(tr.eta, tr.eta_d, tr.eta_dd)})


def test_animate_gif_frames(robot, tmp_path, capsys):
    csv = tmp_path / "trajectory.csv"
    _short_csv(robot, csv)
    out = tmp_path / "motion.gif"
    rc = main(
        ["animate", str(csv), "--out", str(out), "--fps", "10", "--speed", "1", "--dpi", "40"]
    )
    assert rc == 0, capsys.readouterr().err
    expected = animation.frame_times(0.0, 0.5, fps=10, speed=1.0).size
    with Image.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == expected == 6, f"{im.n_frames} frames, expected {expected}"
        assert im.info["duration"] == 100, "frame duration != 1000 / fps ms"
    assert f"{expected} frames" in capsys.readouterr().out
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")], "temporary left"


def test_animate_mp4_with_and_without_ffmpeg(robot, tmp_path, capsys, monkeypatch):
    import imageio_ffmpeg

    csv = tmp_path / "trajectory.csv"
    _short_csv(robot, csv)
    out = tmp_path / "motion.mp4"
    args = ["animate", str(csv), "--out", str(out), "--fps", "10", "--speed", "2", "--dpi", "40"]
    assert main(args) == 0, capsys.readouterr().err
    n, _ = imageio_ffmpeg.count_frames_and_secs(str(out))
    assert n == animation.frame_times(0.0, 0.5, 10, 2.0).size == 3, f"{n} frames in the MP4"
    out.unlink()
    monkeypatch.setattr(animation, "ffmpeg_executable", lambda: None)
    assert main(args) == 2
    err = [e for e in capsys.readouterr().err.splitlines() if "warning" not in e]
    assert len(err) == 1 and "ffmpeg" in err[0] and str(out) in err[0], err
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_show_writes_a_png_and_rejects_bad_poses(tmp_path, capsys):
    out = tmp_path / "pose.png"
    assert main(["show", "--robot", "paper", "--pose", "0.05,0.1,-0.05", "--out", str(out)]) == 0
    with Image.open(out) as im:
        assert im.format == "PNG"
    assert "parasitic x" in capsys.readouterr().out
    for pose, words in (
        ("0.05,0.1", "--pose"),
        ("0.05,abc,0", "--pose"),
        ("0.05,nan,0", "--pose"),
        ("0.3,0,0", "unreachable"),
    ):
        bad = tmp_path / "bad.png"
        assert main(["show", "--pose", pose, "--out", str(bad)]) == 2, pose
        err = capsys.readouterr().err.strip().splitlines()
        err = [e for e in err if "warning" not in e]
        assert len(err) == 1 and words in err[0], f"{pose}: {err}"
        assert not bad.exists(), f"{pose}: output written"
    assert main(["show", "--pose", "0.05,0,0", "--out", str(out)]) == 2, "overwrote"
    assert "--force" in capsys.readouterr().err


def _reach_boundary(robot, theta: float = 0.0, phi: float = 0.0) -> np.ndarray:
    """A pose on the edge of the reachable set (a stretched link: singular), by bisection
    in z between a reachable and an unreachable height."""
    from pmplan.errors import UnreachablePoseError

    lo, hi = 0.05, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        try:
            robot.check_poses([mid, theta, phi])
            lo = mid
        except UnreachablePoseError:
            hi = mid
        except Exception:  # singular: still on the reachable side
            lo = mid
    return np.array([lo, theta, phi])


@pytest.mark.parametrize("kind", ["unreachable", "singular"])
def test_animate_names_the_row_of_a_bad_pose(robot, tmp_path, capsys, kind):
    """A bad pose on a row no frame lands on (t = 0.05 s; frames every 0.1 s): exit 2,
    one line naming the file, the data row and the pose; nothing written."""
    from pmplan.io.csvfile import read_csv

    csv = tmp_path / "trajectory.csv"
    _short_csv(robot, csv)
    table = read_csv(csv)
    bad = np.array([0.5, 0.0, 0.0]) if kind == "unreachable" else _reach_boundary(robot)
    row = 3  # 1-based data row, t = 0.05 s
    for name, v in zip(("z", "theta", "phi"), bad, strict=True):
        table[name][row - 1] = v
    write_csv(csv, table)
    out = tmp_path / "motion.gif"
    rc = main(["animate", str(csv), "--out", str(out), "--fps", "10", "--dpi", "40"])
    err = [e for e in capsys.readouterr().err.splitlines() if "warning" not in e]
    assert rc == 2, f"a {kind} pose in row {row}: status {rc}, {err}"
    assert len(err) == 1, f"not one error line: {err}"
    assert str(csv) in err[0] and f"data row {row}" in err[0], f"file or row not named: {err}"
    assert kind in err[0] and f"{bad[0]:.3g}"[:4] in err[0], f"reason or value missing: {err}"
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def _artist_data(art: dict) -> dict[str, list[np.ndarray]]:
    """The data each moving artist holds [mm] (and the texts' strings), by part."""

    def arr(a) -> np.ndarray:
        return np.asarray(a, dtype=float)

    out: dict[str, list] = {}
    for part in ("links", "joint_axes", "frame", "rails", "workspace"):
        out[part] = [arr(line.get_data_3d()) for line in art[part]]
    out["parasitic"] = [arr(art["parasitic"][i].get_data_3d()) for i in (0, 1)]
    out["parasitic"].append(arr(art["parasitic"][2]._offsets3d))
    out["joints"] = [arr(sc._offsets3d) for sc in art["joints"]]
    out["sliders"] = [arr(c._faces) for c in art["sliders"]]
    out["platform"] = [arr(art["platform"][0]._faces)]
    out["forces"] = [arr(q._segments3d) for q in art["forces"]]
    for part in ("joint_texts", "frame_texts", "force_texts"):
        out[part] = [arr(t.get_position_3d()) for t in art[part]]
    out["strings"] = [t.get_text() for t in art["texts"]]
    return out


def test_update_mechanism_equals_a_fresh_drawing(robot):
    """The animation moves the artists of its first frame (update_mechanism) instead of
    redrawing: at seeded poses they must hold what a fresh draw_mechanism gives them."""
    from pmplan.plotting.drawing import update_mechanism

    poses = random_poses(robot, 4, seed=7)
    f = np.random.default_rng(7).uniform(-200.0, 200.0, (4, 3))
    geoms = mechanism_geometries(robot, poses, f=f, force_scale=1e-4)
    fig = plt.figure()
    ax_moved, ax_fresh = (fig.add_subplot(1, 2, k, projection="3d") for k in (1, 2))
    art = draw_mechanism(ax_moved, geoms[0])
    for k in (1, 2, 3, 0):
        update_mechanism(ax_moved, art, geoms[k])
        ax_fresh.cla()
        want = _artist_data(draw_mechanism(ax_fresh, geoms[k]))
        got = _artist_data(art)
        assert got.keys() == want.keys()
        assert got["strings"] == want["strings"], f"pose {k}: texts differ"
        for part in want:
            if part == "strings":
                continue
            assert len(got[part]) == len(want[part]), f"pose {k}: {part} count"
            for a, b in zip(got[part], want[part], strict=True):
                np.testing.assert_allclose(
                    a, b, rtol=0, atol=TOL_ARTIST, err_msg=f"pose {k}: {part} not moved"
                )
    assert len(ax_moved.collections) == len(ax_fresh.collections), "arrows pile up"
    plt.close(fig)


#: docs/drawing.md's still at the peak |f1| along (49) (501 samples, as
#: docs/make_drawing_figures.py): t [s], f [N], q [mm], parasitic x, y [mm].
STILL_T = "0.048"
STILL_F = ("-267.9", "199.0", "-26.1")
STILL_Q_MM = ("125.41", "-108.53", "121.89")
STILL_XY_MM = ("-3.55", "7.22")


def test_still_figures_of_drawing_md(robot):
    """The figures docs/drawing.md quotes for its drawing, each within one unit of its
    last digit."""

    def stated(value: float, text: str, what: str) -> None:
        unit = 10.0 ** -len(text.split(".")[1])
        assert abs(value - float(text)) <= unit, f"{what}: {value:.6g}, stated {text}"

    tr = paper_trajectory(501)
    f = robot.actuation_forces(tr.eta, tr.eta_d, tr.eta_dd)
    k = int(np.argmax(np.abs(f[:, 0])))
    geom = mechanism_geometry(robot, tr.eta[k], f=f[k])
    stated(float(tr.t[k]), STILL_T, "time of the peak |f1| [s]")
    for i in range(robot.m):
        stated(float(f[k, i]), STILL_F[i], f"f{i + 1} [N]")
        stated(float(geom.q[i] * MM), STILL_Q_MM[i], f"q{i + 1} [mm]")
    for v, text, name in zip(geom.parasitic_xy, STILL_XY_MM, "xy", strict=True):
        stated(float(v) * MM, text, f"parasitic {name} [mm]")
