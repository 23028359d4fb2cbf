"""The run log's column schema as code: one row per controller step, SI units, angles in rad CCW from east,
positions are box centres (the columns are described in ``COLUMNS`` and ``HUMAN_COLUMNS``).

Per-human columns are ``<id>_<field>``; per-human controller columns ``<id>_ctrl_<name>``.  A human id may
not hold ``_`` and may not be one of ``RESERVED_IDS`` (the first ``_``-separated word of every fixed column,
``ctrl`` and the robot's id), so the first word of a column names its owner and no human id can overwrite
a log column (``check_human_ids``; a human ``ref`` would have written ``ref_x``).
"""

from __future__ import annotations

import re
from typing import NamedTuple

import pandas as pd


class Column(NamedTuple):
    name: str
    unit: str
    meaning: str


COLUMNS: tuple[Column, ...] = (
    Column("t", "s", "time since the robot entered"),
    Column("sumo_time", "s", "SUMO's clock"),
    Column("x", "m", "robot box centre x"),
    Column("y", "m", "robot box centre y"),
    Column("psi", "rad", "robot heading"),
    Column("ux", "m/s", "robot forward speed"),
    Column("uy", "m/s", "robot lateral speed"),
    Column("r", "rad/s", "robot yaw rate"),
    Column("delta", "rad", "applied steering (after the actuator limits)"),
    Column("fx", "N", "applied longitudinal force (after the actuator limits)"),
    Column("ref_x", "m", "reference x at t"),
    Column("ref_y", "m", "reference y at t"),
    Column("ref_heading", "rad", "reference heading at t"),
    Column("ref_v", "m/s", "reference speed at t"),
    Column("control_time", "s", "wall time of the controller's step"),
    Column("min_dist", "m", "signed box distance to the nearest vehicle (humans and traffic)"),
    Column("nearest", "", "id of that vehicle"),
    Column("collided", "", "min_dist < 0 (our check)"),
    Column("off_road", "", "a corner of the robot's box is off the lanes"),
    Column("n_vehicles", "", "vehicles in the context range"),
    Column("pose_error", "m", "robot box centre in SUMO minus the plugin's (NaN between SUMO steps)"),
    Column("sumo_collision", "", "SUMO reported a collision of the robot or a human in the step ending here"),
    Column("pair_min_V", "m", "least V over all pairs (designated humans and traffic in the context range) at the "
                              "true relative state, size-corrected (reachability.pairs); NaN without V or pairs"),
    Column("pair_min_id", "", "id of that pair ('' if none)"),
    Column("pair_binding", "", "id of the binding pair: least V among those whose usable V the controller saw at "
                               "or below eps (the first HJI slot, the switching controller's target; '' if none)"),
    Column("pair_binding_V", "m", "V of the binding pair as the controller saw it (NaN if none)"),
    Column("pair_active", "", "pairs with HJI rows in the QP this step (control.StepInfo.constrained)"),
    Column("pair_critical", "", "pairs the controller saw with a usable V at or below eps"),
    Column("pair_clamped", "", "pairs whose true relative state was 'clamped' (reachability.off_grid)"),
    Column("pair_unverified", "", "pairs whose true relative state was 'unverified'"),
    Column("pair_traffic_dist", "m", "signed box distance to the nearest traffic vehicle (inf if none)"),
    Column("pair_traffic_id", "", "id of that traffic vehicle ('' if none)"),
)
"""Fixed columns, in log order (the controller's ``info_columns`` come after the per-human columns)."""

HUMAN_COLUMNS: tuple[Column, ...] = (
    Column("x", "m", "true box centre x"),
    Column("y", "m", "true box centre y"),
    Column("psi", "rad", "true heading"),
    Column("v", "m/s", "true speed"),
    Column("seen_x", "m", "perceived x (Kalman estimate, or the truth without noise)"),
    Column("seen_y", "m", "perceived y"),
    Column("dist", "m", "signed box distance to the robot"),
    Column("V", "m", "value function at the true relative state (NaN without one; off its grid: see grid)"),
    Column("grid", "", "where that state lay against V's grid (reachability.off_grid.LABELS: 'in grid', 'far' "
                       "(beyond the position extent: V at the box plus the distance beyond it), 'clamped' "
                       "(conservative correction), 'unverified' (fallback); '' without V)"),
)
"""Per-human fields: column ``<id>_<field>``."""

INFO_PREFIX = "ctrl"
"""Controller columns: ``ctrl_<name>``, ``ctrl_<name>_<k>`` and per human ``<id>_ctrl_<name>``."""
ROBOT_ID = "robot"
RESERVED_IDS = frozenset({c.name.split("_")[0] for c in COLUMNS} | {INFO_PREFIX, ROBOT_ID})
_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9.\-]*")


def human_column(human_id: str, field: str) -> str:
    return f"{human_id}_{field}"


def human_id_problem(human_id: str) -> str | None:
    """Why ``human_id`` cannot name a human in the log (None if it can)."""
    if not isinstance(human_id, str) or not _ID.fullmatch(human_id):
        return "must be letters, digits, '.' or '-' (no '_': it separates the id from the column's field)"
    if human_id in RESERVED_IDS:
        return f"is reserved by the run log (reserved: {', '.join(sorted(RESERVED_IDS))})"
    return None


def human_ids(log: pd.DataFrame) -> list[str]:
    """Ids of the humans in ``log``: first words of ``<id>_x`` columns that have every human field."""
    cols = set(log.columns)
    out = []
    for c in log.columns:
        if isinstance(c, str) and c.endswith("_x") and c.count("_") == 1:
            hid = c[:-2]
            if hid not in RESERVED_IDS and all(human_column(hid, f.name) in cols for f in HUMAN_COLUMNS[:4]):
                out.append(hid)
    return out


def require(log: pd.DataFrame, names, what: str) -> None:
    """ValueError naming the missing columns unless ``log`` has every column in ``names``."""
    missing = [c for c in names if c not in log.columns]
    if missing:
        raise ValueError(f"log has no column(s) {missing}; {what} needs a weaving_cosim run log "
                         "(weaving_cosim.runlog.schema)")
