"""Time-optimal retiming along a path with TOPP-RA (``pmplan.retiming.retime`` is the only
module that imports toppra)."""

from pmplan.retiming.retime import RetimeLimits, RetimeResult, path_coefficients, retime

__all__ = ["RetimeLimits", "RetimeResult", "path_coefficients", "retime"]
