"""The interaction planner inside the real SUMO co-simulation (libsumo): the paper's side-by-side swap
on the merge network completes without collision, and the fitting routine reads the run's log."""

import numpy as np
import pytest

pytest.importorskip("libsumo")

from weaving_cosim.cosim.loop import run_scenario  # noqa: E402
from weaving_cosim.cosim.network import build_network  # noqa: E402
from weaving_cosim.cosim.road import load_network_map  # noqa: E402
from weaving_cosim.planning import InteractionPlanner, fit_human_model
from weaving_cosim.runlog import human_ids  # noqa: E402
from weaving_cosim.scenario import load_scenario, scenario_from_dict  # noqa: E402

SCENARIO = "sumo_scenarios/scenarios/merge_swap.toml"


@pytest.fixture(scope="module")
def swap_run():
    base = load_scenario(SCENARIO)
    d = base.to_dict()
    d["robot"]["planner"] = "interaction"
    d["robot"]["controller"] = "tracking"
    d["value_function"]["path"] = ""
    d["sumo"]["demand"] = "medium"
    scenario = scenario_from_dict(d, base.source)
    road = load_network_map(build_network(scenario.sumo.network)).road
    planner = InteractionPlanner(road=road, goal_lane=scenario.robot.goal_lane)
    return run_scenario(scenario, planner=planner), road, planner


def test_swap_completes_without_collision(swap_run):
    result, road, planner = swap_run
    s = result.summary
    assert s["weave_completed"] and not s["collided"] and not s["sumo_collision"] and not s["off_road"], s
    assert planner.last_info is not None and planner.last_info.t > 20.0  # replanned all run long
    log = result.log
    inside = (log["x"] >= road.weave_start_x) & (log["x"] <= road.weave_end_x)
    done = log[inside & (np.abs(log["y"] - road.lane_y[1]) < 0.5)]
    assert done["x"].iloc[0] < road.weave_end_x


def test_fit_reads_the_cosimulation_log(swap_run):
    result, road, _ = swap_run
    assert human_ids(result.log) == ["human"]
    fit = fit_human_model([result.log], road, n_iter=2, robot_goal_lane=1)
    assert fit.n_tracks == 1 and fit.n_transitions > 200
    assert np.isfinite(fit.log_likelihood) and fit.responsibilities.shape == (1, 4)
    assert fit.params.obs_sigma_a > 0 and fit.params.merge_gap > 0
