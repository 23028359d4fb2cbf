"""Per-run safety statistics of a co-simulation log, read through ``weaving_cosim.runlog``: the definitions
(deviation from the plan, lateral acceleration, intervention, lane excursion) are those of
``weaving_cosim.runlog.summary``, computed there once for the run summary and for analysis.
"""

from weaving_cosim.runlog.schema import human_ids
from weaving_cosim.runlog.summary import AVOID_MODES, REQUIRED, intervention, min_value, plan_deviation, run_statistics

__all__ = ["AVOID_MODES", "REQUIRED", "human_ids", "intervention", "min_value", "plan_deviation", "run_statistics"]
