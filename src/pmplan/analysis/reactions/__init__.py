"""Joint reactions and the compatible deformation of the over-constraint (paper eqs. 35-44).

One module per concern (the derivation is in ``expressions``' docstring):

- ``expressions``: the symbolic Newton-Euler solution body by body and the compatibility
  conditions (``reaction_expressions``, COMPATIBILITY, JOINT_NAMES);
- ``rigid``: the paper's full rigid system in its own unknowns, for inspection and tests;
- ``functions``: the expressions as CasADi Functions cached per robot
  (``reaction_functions``) and the planner's ``deformation_point_function``;
- ``api``: numeric results at given states (``solve_reactions``, ``joint_reactions``,
  ``deformation``).

Every name below is importable from ``pmplan.analysis.reactions`` itself.
"""

from pmplan.analysis.reactions.api import (
    Deformation,
    Reactions,
    deformation,
    joint_reactions,
    solve_reactions,
)
from pmplan.analysis.reactions.expressions import (
    COMPATIBILITY,
    DEFAULT_COMPATIBILITY,
    JOINT_BODIES,
    JOINT_COMPONENTS,
    JOINT_NAMES,
    RAILS,
    reaction_expressions,
    redundant_modes,
)
from pmplan.analysis.reactions.functions import (
    ReactionFunctions,
    build_reaction_functions,
    deformation_point_function,
    reaction_functions,
)
from pmplan.analysis.reactions.rigid import joint_bases, rigid_system_expressions

__all__ = [
    "COMPATIBILITY",
    "DEFAULT_COMPATIBILITY",
    "JOINT_BODIES",
    "JOINT_COMPONENTS",
    "JOINT_NAMES",
    "RAILS",
    "Deformation",
    "ReactionFunctions",
    "Reactions",
    "build_reaction_functions",
    "deformation",
    "deformation_point_function",
    "joint_bases",
    "joint_reactions",
    "reaction_expressions",
    "reaction_functions",
    "redundant_modes",
    "rigid_system_expressions",
    "solve_reactions",
]
