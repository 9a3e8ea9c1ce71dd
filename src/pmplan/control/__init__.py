"""From plan to controller: generated C of the model, setpoints, closed-loop tracking,
and model-predictive control along a plan (``MPC``, ``MPCOptions``)."""

from pmplan.control.mpc import MPC, MPCOptions

__all__ = ["MPC", "MPCOptions"]
