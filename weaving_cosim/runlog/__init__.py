"""The run log: one row per controller step (column schema as code in ``schema``), row building
(``rows``), the one run summary (``summary``), the traffic file beside the log (``traffic``) and the run's
files (``io``).

The co-simulation (``weaving_cosim.cosim``) writes logs through it; ``analysis`` and
``planning.fit`` read them through it.
"""

from .io import read_log, read_summary, write_run
from .rows import info_columns
from .schema import COLUMNS, HUMAN_COLUMNS, RESERVED_IDS, human_column, human_id_problem, human_ids
from .summary import min_value, run_statistics, summarize
from .traffic import TRAFFIC_COLUMNS, TRAFFIC_FILE, read_traffic

__all__ = ["COLUMNS", "HUMAN_COLUMNS", "RESERVED_IDS", "human_column", "human_id_problem", "human_ids",
           "info_columns", "min_value", "read_log", "read_summary", "read_traffic", "run_statistics", "summarize",
           "TRAFFIC_COLUMNS", "TRAFFIC_FILE", "write_run"]
