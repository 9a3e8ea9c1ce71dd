"""Joint reactions and compatible deformation against time (like the paper's Figs. 4 and 5)."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import ArrayLike

if TYPE_CHECKING:
    from pmplan.analysis.reactions import Deformation

_COMPONENTS = ("X", "Y", "Z")


def _robust_ylim(ax: Axes, values: ArrayLike, factor: float = 3.0) -> None:
    """Clip the y-range to factor x the 90th percentile of |values| (a pole would flatten
    every other curve); the clipped curves leave the axes."""
    v = np.abs(np.asarray(values))
    v = v[np.isfinite(v)]
    if v.size == 0:
        return
    q = np.percentile(v, 90)
    if q > 0 and v.max() > factor * q:
        ax.set_ylim(-factor * q, factor * q)


def _mark(ax: Axes, t_marks: Iterable[float] | None) -> None:
    """A dashed vertical line at each of the times t_marks [s]."""
    for t in t_marks or ():
        ax.axvline(t, color="k", lw=0.8, ls="--")


def plot_reactions(
    t: ArrayLike,
    wrenches: Mapping[str, ArrayLike],
    f: ArrayLike,
    title: str = "",
    t_marks: Iterable[float] | None = None,
    clip: bool = True,
) -> Figure:
    """Fig. 4: per limb i (rows in pairs: forces [N], moments [N m]), the reactions of
    P_i, A_i, B_i (columns), X/Y/Z components in base axes; f_i [N] on the P_i panel.

    t (n,) [s]; wrenches: joint name -> (n, 6) (F, M about the joint centre); f (n, 3) [N];
    t_marks: times to mark with a dashed line (e.g. a singularity of the compatibility).
    """
    fig, axes = plt.subplots(6, 3, figsize=(11, 13), sharex=True)
    colors = ("C0", "C1", "C2")
    for i in (1, 2, 3):
        for j, kind in enumerate(("P", "A", "B")):
            W = np.asarray(wrenches[f"{kind}{i}"])
            for r, (part, unit) in enumerate(((slice(0, 3), "N"), (slice(3, 6), "N m"))):
                ax = axes[2 * (i - 1) + r, j]
                vals = W[:, part]
                for c in range(3):
                    ax.plot(t, vals[:, c], color=colors[c], label=_COMPONENTS[c])
                if kind == "P" and r == 0:
                    ax.plot(t, np.asarray(f)[:, i - 1], "k-", lw=1.2, label=f"f{i}")
                    vals = np.column_stack([vals, np.asarray(f)[:, i - 1]])
                if clip:
                    _robust_ylim(ax, vals)
                _mark(ax, t_marks)
                name = "force" if r == 0 else "moment"
                ax.set_title(f"{kind}{i} {name}", fontsize=9)
                ax.set_ylabel(f"[{unit}]", fontsize=8)
                ax.tick_params(labelsize=8)
                ax.grid(True, alpha=0.3)
    axes[0, 0].legend(ncol=4, fontsize=7)
    axes[1, 0].legend(ncol=3, fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    if title:
        fig.suptitle(title)
    return fig


def plot_deformation(
    t: ArrayLike,
    curves: Mapping[str, Deformation],
    title: str = "",
    t_marks: Iterable[float] | None = None,
    clip: bool = True,
) -> Figure:
    """Fig. 5: deflection of B_i along u [mm] and twist about the link axis [mrad] of
    links 1 and 2 against t [s].

    curves: label -> Deformation (deflection, twist: (n, 2) [m], [rad]); the first is
    drawn solid, the others dashed.
    """
    fig, axes = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for k, (label, d) in enumerate(curves.items()):
        ls = "-" if k == 0 else "--"
        for i, c, lw in ((0, "C0", 2.6), (1, "C1", 1.2)):  # link 1 wider: visible when equal
            for ax, v in ((axes[0], d.deflection), (axes[1], d.twist)):
                ax.plot(t, 1e3 * v[:, i], ls, color=c, lw=lw, label=f"link {i + 1} {label}")
    if clip:
        for ax, key in ((axes[0], "deflection"), (axes[1], "twist")):
            _robust_ylim(
                ax, np.concatenate([1e3 * getattr(d, key).ravel() for d in curves.values()])
            )
    axes[0].set_ylabel("deflection along u [mm]")
    axes[1].set_ylabel("twist about link axis [mrad]")
    for ax in axes:
        _mark(ax, t_marks)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    if title:
        axes[0].set_title(title)
    return fig
