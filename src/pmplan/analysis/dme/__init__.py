"""Dynamic manipulability ellipsoids (DME), indices and workspace maps (paper §4, eqs. 45-48).

One module per concern (the derivation is in ``ellipsoids``' docstring):

- ``ellipsoids``: the symbolic matrices and closed-form singular values as CasADi Functions
  (``dme_functions``), the indices and ellipsoids at one pose (``dme_indices``,
  ``dme_ellipsoids``);
- ``batch``: the indices over many poses, never raising (``evaluate_points``, STATUS_*);
- ``maps``: the workspace grid ``dme_map`` and its result ``DmeMap``;
- ``files``: a DmeMap as NPZ (``save_dme_map``, ``load_dme_map``) and CSV tables.

Every name below is importable from ``pmplan.analysis.dme`` itself.
"""

from pmplan.analysis.dme.batch import (
    JIT_MIN_POINTS,
    ROOT_SINGULAR_FRACTION,
    STATUS_BEYOND_SINGULARITY,
    STATUS_NAMES,
    STATUS_OK,
    STATUS_SINGULAR,
    STATUS_UNREACHABLE,
    evaluate_points,
)
from pmplan.analysis.dme.ellipsoids import (
    W_SINGULAR,
    DmeEllipsoids,
    DmeFunctions,
    dme_ellipsoids,
    dme_expressions,
    dme_functions,
    dme_indices,
)
from pmplan.analysis.dme.files import (
    NPZ_KEYS,
    load_dme_map,
    save_dme_map,
    write_global_csv,
    write_map_csv,
)
from pmplan.analysis.dme.maps import DmeMap, dme_map

__all__ = [
    "JIT_MIN_POINTS",
    "NPZ_KEYS",
    "ROOT_SINGULAR_FRACTION",
    "STATUS_BEYOND_SINGULARITY",
    "STATUS_NAMES",
    "STATUS_OK",
    "STATUS_SINGULAR",
    "STATUS_UNREACHABLE",
    "W_SINGULAR",
    "DmeEllipsoids",
    "DmeFunctions",
    "DmeMap",
    "dme_ellipsoids",
    "dme_expressions",
    "dme_functions",
    "dme_indices",
    "dme_map",
    "evaluate_points",
    "load_dme_map",
    "save_dme_map",
    "write_global_csv",
    "write_map_csv",
]
