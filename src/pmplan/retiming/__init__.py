"""Time-optimal retiming along a path with TOPP-RA.

Modules: ``limits`` (RetimeLimits, RetimeResult), ``coefficients`` (the model along
a path, CasADi), ``bridge`` (the only module importing toppra: constraints and the
algorithm), ``verify`` (the dense-grid check by the closed-form model), ``retime``
(the steps in order). Importing this package does not import toppra: ``retime``
imports the bridge when it first runs.
"""

from pmplan.retiming.coefficients import path_coefficients
from pmplan.retiming.limits import RetimeLimits, RetimeResult
from pmplan.retiming.retime import retime

__all__ = ["RetimeLimits", "RetimeResult", "path_coefficients", "retime"]
