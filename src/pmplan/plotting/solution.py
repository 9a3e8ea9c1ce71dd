"""Plots of a planned trajectory: eta, q and f against t, with the limits drawn."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from pmplan.motion.trajectory import Trajectory
    from pmplan.planning.problem import Limits

_C = ("C0", "C1", "C2")


def _hlines(ax: Axes, values: ArrayLike | None, scale: float, style: str = ":") -> None:
    """Horizontal lines at scale * values (broadcast to (3,)), one colour per axis i."""
    if values is None:
        return
    for i, v in enumerate(np.broadcast_to(values, (3,))):
        if np.isfinite(v):
            ax.axhline(scale * v, color=_C[i], lw=0.8, ls=style)


def plot_solution(traj: Trajectory, limits: Limits | None = None, title: str = "") -> Figure:
    """Figure with three panels: eta (z [mm], theta and phi [deg]), q [mm], f [N].

    traj: a Trajectory whose extra holds q1..q3 [m] and f1..f3 [N]; limits: an
    ocp.Limits (the eta box, strokes, |f| limits are drawn as dotted lines).
    """
    t = traj.t
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 8.5), sharex=True)
    ax = axes[0]
    ax.plot(t, 1e3 * traj.eta[:, 0], "C0", label="z [mm]")
    ax.plot(t, np.degrees(traj.eta[:, 1]), "C1", label="theta [deg]")
    ax.plot(t, np.degrees(traj.eta[:, 2]), "C2", label="phi [deg]")
    if limits is not None:
        for bound in (limits.eta_lower, limits.eta_upper):
            scale = np.array([1e3, np.degrees(1), np.degrees(1)])
            for i in range(3):
                ax.axhline(scale[i] * bound[i], color=_C[i], lw=0.8, ls=":")
    ax.set_ylabel("eta")
    ax.legend(ncol=3, fontsize=8)
    ax = axes[1]
    for i in range(3):
        ax.plot(t, 1e3 * traj.extra[f"q{i + 1}"], _C[i], label=f"q{i + 1}")
    if limits is not None:
        _hlines(ax, limits.q_lower, 1e3)
        _hlines(ax, limits.q_upper, 1e3)
    ax.set_ylabel("actuator coordinate [mm]")
    ax.legend(ncol=3, fontsize=8)
    ax = axes[2]
    for i in range(3):
        ax.plot(t, traj.extra[f"f{i + 1}"], _C[i], label=f"f{i + 1}")
    if limits is not None and limits.f_max is not None:
        _hlines(ax, limits.f_max, 1.0)
        _hlines(ax, -np.asarray(limits.f_max), 1.0)
    ax.set_ylabel("actuator force [N]")
    ax.set_xlabel("t [s]")
    ax.legend(ncol=3, fontsize=8)
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if title:
        axes[0].set_title(title)
    return fig


def plot_force_overlay(
    curves: Mapping[str, tuple[np.ndarray, np.ndarray]], title: str = ""
) -> Figure:
    """Forces of several trajectories overlaid: curves {label: (t (n,), f (n, 3))}."""
    fig, axes = plt.subplots(3, 1, figsize=(7.5, 7.5), sharex=True)
    for k, (label, (t, f)) in enumerate(curves.items()):
        for i in range(3):
            axes[i].plot(t, f[:, i], color=f"C{k}", label=label)
    for i, ax in enumerate(axes):
        ax.set_ylabel(f"f{i + 1} [N]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    if title:
        axes[0].set_title(title)
    return fig
