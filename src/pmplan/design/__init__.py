"""Design studies: sweeps of robot parameters (study files, designs, per-design figures,
the Dask runner streaming to Parquet, Pareto fronts, robot files of the chosen designs)."""

from pmplan.design.designs import design_params, designs, robot_data
from pmplan.design.study import DESIGN_KEYS, Study, load_study

__all__ = ["DESIGN_KEYS", "Study", "design_params", "designs", "load_study", "robot_data"]
