"""Plots (PNG). The only package of pmplan that imports matplotlib.

Plots show mm and degrees; the data behind them stay in SI units. No backend is
forced here: headless runs fall back to Agg, notebooks keep their inline backend.
"""

from __future__ import annotations

from .common import save_figure
from .crosscheck import plot_crosscheck
from .dme import plot_dme_global, plot_dme_maps
from .drawing import draw_mechanism, plot_mechanism
from .forces import plot_forces
from .model import plot_benchmark, plot_forces_vs_paper, plot_parasitic
from .reactions import plot_deformation, plot_reactions
from .retime import plot_retime
from .solution import plot_force_overlay, plot_solution
from .study import plot_pareto
from .tracking import plot_tracking

__all__ = [
    "plot_benchmark",
    "draw_mechanism",
    "plot_crosscheck",
    "plot_deformation",
    "plot_dme_global",
    "plot_dme_maps",
    "plot_force_overlay",
    "plot_pareto",
    "plot_forces",
    "plot_forces_vs_paper",
    "plot_mechanism",
    "plot_parasitic",
    "plot_reactions",
    "plot_retime",
    "plot_solution",
    "plot_tracking",
    "save_figure",
]
