"""pmplan's actuator forces overlaid with the Exudyn engine's (like the paper's Fig. 3)."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.figure import Figure
from numpy.typing import ArrayLike


def plot_crosscheck(
    t: ArrayLike, f_model: ArrayLike, f_engine: ArrayLike, title: str = "", markers: int = 26
) -> Figure:
    """Figure: f (n, 3) [N] of pmplan (lines) and of the engine (markers) against t (n,) [s],
    and below, the difference f_engine - f_model [N] on its own scale.

    markers: about how many engine samples are marked per actuator.
    """
    t_s = np.asarray(t, float)
    f_m = np.asarray(f_model, float)
    f_e = np.asarray(f_engine, float)
    fig, (ax, ax_d) = plt.subplots(
        2, 1, figsize=(7, 6), sharex=True, gridspec_kw={"height_ratios": [2, 1]}
    )
    colors = ("C0", "C1", "C2")
    every = max(1, t_s.size // max(markers, 1))
    for i in range(3):
        ax.plot(t_s, f_m[:, i], color=colors[i], lw=1.5, label=f"f{i + 1} pmplan")
        ax.plot(
            t_s[::every],
            f_e[::every, i],
            "o",
            mfc="none",
            ms=5,
            color=colors[i],
            label=f"f{i + 1} Exudyn",
        )
        ax_d.plot(t_s, f_e[:, i] - f_m[:, i], color=colors[i], lw=1, label=f"f{i + 1}")
    ax.set_ylabel("actuator force [N]")
    ax.grid(True, alpha=0.3)
    ax.legend(ncol=3, fontsize=8)
    if title:
        ax.set_title(title)
    peak = float(np.abs(f_m).max()) or 1.0
    worst = float(np.abs(f_e - f_m).max())
    ax_d.set_ylabel("Exudyn - pmplan [N]")
    ax_d.set_xlabel("t [s]")
    ax_d.grid(True, alpha=0.3)
    ax_d.legend(ncol=3, fontsize=8)
    ax_d.set_title(f"largest difference {worst:.3g} N = {worst / peak:.2e} of peak", fontsize=9)
    return fig
