"""Figures of the model: the mechanism at a pose, its parasitic motion, a benchmark bar chart."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, cast

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure, SubFigure
from mpl_toolkits.mplot3d.axes3d import Axes3D
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from pmplan.model.robot import Pose


def plot_mechanism(pose: Pose, ax: Axes3D | None = None, title: str = "") -> Figure | SubFigure:
    """3-D sketch of the 2PUR-PSR at one Pose (robot.inverse_kinematics(eta)), in mm.

    Rails (dotted), links A_i B_i, the platform triangle B1 B2 B3 with its centre P_m
    and its u, v, w axes, the mass centres of the seven bodies. ax: a 3-D Axes to draw
    in (default: a new figure); returns the figure (or subfigure) that holds it.
    """
    fig: Figure | SubFigure
    if ax is None:
        fig = plt.figure(figsize=(6, 5))
        ax = cast(Axes3D, fig.add_subplot(projection="3d"))
    else:
        fig = ax.figure
    mm = 1e3
    pts = {k: mm * np.asarray(v) for k, v in pose.points.items()}
    P = mm * np.asarray(pose.position)
    reach = max(np.abs(np.concatenate(list(pts.values()))).max(), 1.0) * 1.1
    ax.plot([0, 0], [-reach, reach], [0, 0], "k:", lw=0.8)
    ax.plot([0, reach], [0, 0], [0, 0], "k:", lw=0.8)
    for i, c in ((1, "C0"), (2, "C1"), (3, "C2")):
        A, B = pts[f"A{i}"], pts[f"B{i}"]
        ax.plot(*zip(A, B, strict=True), "-", color=c, lw=3, label=f"link {i}")
        ax.scatter(A[0], A[1], A[2], color=c, marker="s", s=40)
    tri = np.array([pts["B1"], pts["B3"], pts["B2"], pts["B1"]])
    ax.plot(tri[:, 0], tri[:, 1], tri[:, 2], "k-", lw=1.5)
    ax.plot(*zip(pts["B1"], pts["B2"], strict=True), "k-", lw=1.5)
    R = np.asarray(pose.rotation)
    for k, c in enumerate(("r", "g", "b")):
        ax.quiver(*P, *(20 * R[:, k]), color=c, lw=1)
    com = np.array([mm * np.asarray(v) for v in pose.com.values()])
    ax.scatter(com[:, 0], com[:, 1], com[:, 2], color="k", s=8, label="mass centres")
    ax.set_xlabel("X [mm]")
    ax.set_ylabel("Y [mm]")
    ax.set_zlabel("Z [mm]")
    ax.set_box_aspect((1, 2, 1))
    z, th, ph = pose.eta
    ax.set_title(
        title
        or f"z = {mm * z:.0f} mm, theta = {np.degrees(th):.1f} deg, phi = {np.degrees(ph):.1f} deg"
    )
    ax.legend(fontsize=7, loc="upper left")
    return fig


def plot_parasitic(
    theta: ArrayLike, phi: ArrayLike, z_levels: Sequence[float], x: np.ndarray, y: np.ndarray
) -> Figure:
    """Contours of the parasitic translations x, y [m] (shown in mm) over (theta, phi).

    theta (nt,), phi (np,) [rad]; z_levels (nz,) [m]; x, y (nz, nt, np) [m].
    """
    nz = len(z_levels)
    fig, axes = plt.subplots(2, nz, figsize=(3.4 * nz, 6.0), squeeze=False, layout="constrained")
    TH, PH = np.meshgrid(np.degrees(theta), np.degrees(phi), indexing="ij")
    for row, (name, val) in enumerate((("x", x), ("y", y))):
        for k, z in enumerate(z_levels):
            ax = axes[row, k]
            cs = ax.contourf(TH, PH, 1e3 * val[k], levels=15, cmap="RdBu_r")
            ax.contour(TH, PH, 1e3 * val[k], levels=[0.0], colors="k", linewidths=0.8)
            fig.colorbar(cs, ax=ax, label=f"{name} [mm]")
            ax.set_title(f"{name}, z = {1e3 * z:.0f} mm", fontsize=9)
            ax.set_xlabel("theta [deg]")
            ax.set_ylabel("phi [deg]")
    return fig


def plot_benchmark(
    names: Sequence[str],
    single_us: ArrayLike,
    batched_us: ArrayLike,
    instructions: ArrayLike,
    title: str = "",
) -> Figure:
    """Bar charts of time per state [us] (single call, batched map) and n_instructions()."""
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.2))
    x = np.arange(len(names))
    axes[0].bar(x - 0.2, single_us, 0.4, label="single call")
    axes[0].bar(x + 0.2, batched_us, 0.4, label="map over 10,000")
    axes[0].set_ylabel("time per state [us]")
    axes[0].legend(fontsize=8)
    axes[1].bar(x, instructions, 0.5, color="C2")
    axes[1].set_ylabel("n_instructions()")
    for ax in axes:
        ax.set_xticks(x, names, fontsize=8, rotation=30, ha="right")
        ax.grid(True, axis="y", alpha=0.3)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_forces_vs_paper(
    t: ArrayLike, f: np.ndarray, f_static: np.ndarray, paper_peaks: ArrayLike, title: str = ""
) -> Figure:
    """Forces f (n, 3) [N] along a trajectory, their static part f_static (n, 3) dashed,
    and the paper's peak |f_i| (3,) [N] as dotted lines of the same colour, at the
    sign of the model's peak."""
    peaks = np.asarray(paper_peaks, float)
    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    for i, c in enumerate(("C0", "C1", "C2")):
        ax.plot(t, f[:, i], color=c, label=f"f{i + 1} model")
        ax.plot(t, f_static[:, i], "--", color=c, lw=1, label=f"f{i + 1} static part")
        k = int(np.argmax(np.abs(f[:, i])))
        ax.axhline(np.sign(f[k, i]) * peaks[i], color=c, ls=":", lw=1.2)
    ax.plot([], [], "k:", label="paper's peaks (Sec. 5)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("actuator force [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="lower right")
    if title:
        ax.set_title(title, fontsize=10)
    return fig
