"""The independent check with the Exudyn multibody engine (paper Fig. 3): the only package
that imports exudyn, and only when a check runs (``backend.load_exudyn``).

Modules, by concern: ``backend`` (the lazy import, CrosscheckError), ``hermite``
(Motion: eta(t) between samples), ``poses`` (bodies' poses and twists, model side),
``joints`` (joint frames and the removal of the redundancy), ``assembly`` (the
Exudyn model: ``build_engine_model`` with the sliders prescribed or force-driven),
``settings`` (EngineSettings, one run), ``reactions`` (limb 3), ``results`` and
``checks`` (inverse dynamics, forward check, DOF count).
"""

from pmplan.crosscheck.assembly import EngineModel, ForceLaw, build_engine_model
from pmplan.crosscheck.backend import CrosscheckError, exudyn_available
from pmplan.crosscheck.checks import engine_forward_check, engine_inverse_dynamics, model_dof
from pmplan.crosscheck.hermite import Motion
from pmplan.crosscheck.poses import BodyPoses, body_poses
from pmplan.crosscheck.reactions import LIMB3_JOINTS
from pmplan.crosscheck.results import ForwardResult, InverseResult
from pmplan.crosscheck.settings import EngineSettings, simulate, step_count

__all__ = [
    "LIMB3_JOINTS",
    "BodyPoses",
    "CrosscheckError",
    "EngineModel",
    "EngineSettings",
    "ForceLaw",
    "ForwardResult",
    "InverseResult",
    "Motion",
    "body_poses",
    "build_engine_model",
    "engine_forward_check",
    "engine_inverse_dynamics",
    "exudyn_available",
    "model_dof",
    "simulate",
    "step_count",
]
