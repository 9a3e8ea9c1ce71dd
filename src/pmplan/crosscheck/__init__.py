"""The independent check with the Exudyn multibody engine (paper Fig. 3): the only package
that imports exudyn, and only when a check runs."""

from pmplan.crosscheck.engine import (
    LIMB3_JOINTS,
    CrosscheckError,
    EngineSettings,
    ForwardResult,
    InverseResult,
    Motion,
    body_poses,
    engine_forward_check,
    engine_inverse_dynamics,
    exudyn_available,
    model_dof,
)

__all__ = [
    "LIMB3_JOINTS",
    "CrosscheckError",
    "EngineSettings",
    "ForwardResult",
    "InverseResult",
    "Motion",
    "body_poses",
    "engine_forward_check",
    "engine_inverse_dynamics",
    "exudyn_available",
    "model_dof",
]
