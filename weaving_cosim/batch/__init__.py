"""Scenario sweeps: expansion (``sweep``), resumable results (``store``), execution (``runner``)."""

from .runner import BatchResult, execute_case, run_batch
from .store import ResultStore
from .sweep import Case, Sweep, load_sweep, sweep_from_dict

__all__ = ["BatchResult", "Case", "ResultStore", "Sweep", "execute_case", "load_sweep", "run_batch",
           "sweep_from_dict"]
