"""Plots (PNG). The only package of pmplan that imports matplotlib.

Plots show mm and degrees; the data behind them stay in SI units.
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg", force=False)

from .common import save_figure  # noqa: E402
from .crosscheck import plot_crosscheck  # noqa: E402, F401
from .dme import plot_dme_global, plot_dme_maps  # noqa: E402
from .forces import plot_forces  # noqa: E402
from .solution import plot_force_overlay, plot_solution  # noqa: E402
from .model import (  # noqa: E402, F401
    plot_benchmark,
    plot_forces_vs_paper,
    plot_mechanism,
    plot_parasitic,
)
from .reactions import plot_deformation, plot_reactions  # noqa: E402, F401
from .retime import plot_retime  # noqa: E402, F401

__all__ = [
    "plot_dme_global",
    "plot_dme_maps",
    "plot_force_overlay",
    "plot_forces",
    "plot_solution",
    "save_figure",
]
