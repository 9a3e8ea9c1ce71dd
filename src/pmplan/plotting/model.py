"""Figures of the model: its parasitic motion, a benchmark bar chart (the mechanism at a
pose: ``pmplan.plotting.drawing``)."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike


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
