"""Sweep expansion and validation (no SUMO)."""

from pathlib import Path

import pytest

from weaving_cosim.batch import load_sweep
from weaving_cosim.batch.sweep import apply_overrides

DATA = Path(__file__).resolve().parents[1] / "data"


def write_sweep(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{DATA / "batch_base.toml"}"\n' + body)
    return path


def refused(tmp_path: Path, parameter: str, match: str) -> None:
    """A sweep of the one ``[parameters]`` line ``parameter`` is refused with an error matching ``match``."""
    with pytest.raises(ValueError, match=match):
        load_sweep(write_sweep(tmp_path, f"[parameters]\n{parameter}\n"))


def test_product_and_zip_expansion_with_stable_case_ids(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, 'seeds = [1, 2]\n[parameters]\n"robot.speed" = [8.0, 9.0]\n'
                                              '"robot.controller" = ["tracking", "safe", "switching"]\n'))
    assert len(sweep.cases) == 2 * 3 * 2
    assert len({c.case_id for c in sweep.cases}) == len(sweep.cases)
    again = load_sweep(write_sweep(tmp_path, 'seeds = [1, 2]\n[parameters]\n"robot.speed" = [8.0, 9.0]\n'
                                             '"robot.controller" = ["tracking", "safe", "switching"]\n'))
    assert [c.case_id for c in again.cases] == [c.case_id for c in sweep.cases]
    assert again.fingerprint() == sweep.fingerprint()
    zipped = load_sweep(write_sweep(tmp_path, 'mode = "zip"\nseeds = { start = 5, count = 3 }\n[parameters]\n'
                                              '"robot.speed" = [8.0, 9.0]\n"robot.lane_change_start" = [10.0, 20.0]\n'))
    assert len(zipped.cases) == 2 * 3 and {c.seed for c in zipped.cases} == {5, 6, 7}
    scenario = zipped.scenario(zipped.cases[-1])
    assert scenario.robot.speed == 9.0 and scenario.robot.lane_change_start == 20.0 and scenario.seed == 7


def test_behaviour_change_drops_parameters_of_the_old_behaviour(tmp_path):
    base = load_sweep(write_sweep(tmp_path, "")).base
    careless = apply_overrides(base, (("humans.0.behaviour", "careless"),))
    assert careless["humans"][0]["params"] == {}
    d = apply_overrides(careless, (("humans.0.behaviour", "careless"), ("humans.0.params.drift_time", 2.0)))
    assert d["humans"][0]["params"] == {"drift_time": 2.0}


@pytest.mark.parametrize("body, message", [
    ('[parameters]\n"robot.spede" = [1.0]\n', "robot.spede.*not a key of the scenario schema"),
    ('[parameters]\n"humans.3.speed" = [1.0]\n', "humans.3.speed.*not a key"),
    ('[parameters]\n"robot.speed" = []\n', "non-empty list"),
    ("seeds = []\n", "seeds"),
    ('mode = "zip"\n[parameters]\n"robot.speed" = [8.0, 9.0]\n"duration" = [1.0]\n', "equal length"),
    ('[parameters]\n"robot.speed" = [99.0]\n', "robot.speed.*must be a number in"),
    ("colour = 1\n", "unknown key 'colour'"),
])
def test_bad_sweeps_are_rejected_naming_the_file_and_key(tmp_path, body, message):
    path = write_sweep(tmp_path, body)
    with pytest.raises(ValueError, match=message) as exc:
        load_sweep(path)
    assert str(path) in str(exc.value)


def test_missing_base_and_missing_file(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('base = "nope.toml"\n')
    with pytest.raises(ValueError, match="does not exist"):
        load_sweep(path)
    with pytest.raises(FileNotFoundError):
        load_sweep(tmp_path / "absent.toml")


def test_the_multi_agent_sweeps_expand():
    """The shipped multi-agent sweep crosses the controllers with one and four HJI slots on weave_three."""
    root = Path(__file__).resolve().parents[2] / "sumo_scenarios" / "sweeps"
    multi = load_sweep(root / "multi_agent.toml")
    assert len(multi.cases) == 3 * 2 * 5
    assert {dict(c.overrides)["robot.mpc.max_humans"] for c in multi.cases} == {1, 4}
    assert len(load_sweep(root / "weave_success.toml").cases) == 50


@pytest.mark.parametrize("order", ["planner first", "planner last"])
def test_planner_and_reward_keys_can_be_swept_on_a_fixed_plan_base(tmp_path, order):
    """``robot.planner.NAME`` and ``robot.planner.reward.NAME`` on a base whose ``robot.planner`` is a plain
    string: the table is made, and a ``robot.planner`` value in the same sweep sets its kind, in either order (a
    fixed plan with planner settings is the scenario's error)."""
    keys = ['"robot.planner" = ["interaction"]', '"robot.planner.n_samples" = [8]',
            '"robot.planner.reward.v_max" = [20.0, 30.0]']
    if order == "planner last":
        keys = keys[1:] + keys[:1]
    sweep = load_sweep(write_sweep(tmp_path, "[parameters]\n" + "\n".join(keys) + "\n"))
    interaction = [sweep.scenario(c) for c in sweep.cases]
    assert len(interaction) == 2
    assert {(s.robot.planner, dict(s.robot.planner_settings)["n_samples"], dict(s.robot.planner_settings)["reward"])
            for s in interaction} == {("interaction", 8, (("v_max", v),)) for v in (20.0, 30.0)}
    refused(tmp_path, '"robot.planner.reward.v_max" = [20.0]', r"settings \['reward'\] need kind = 'interaction'")
    refused(tmp_path, '"robot.planner.reward.v_top" = [3.0]',
            r"'parameters.\"robot.planner.reward.v_top\"' is not a key")
    refused(tmp_path, '"robot.planner.seed" = [3]', r"'parameters.\"robot.planner.seed\"' is not a key")


def test_a_robot_mpc_key_the_base_does_not_set_can_be_swept(tmp_path):
    """``robot.mpc.NAME`` is any ``[robot.mpc]`` key (an ``MPCSettings`` field), set or not in the base;
    its values reach the case's scenario and are checked by ``MPCSettings``."""
    sweep = load_sweep(write_sweep(tmp_path, 'seeds = [1, 2]\n[parameters]\n"robot.mpc.n_hji_steps" = [3, 6]\n'
                                   '[random]\n"robot.mpc.w_hji" = { dist = "uniform", low = 400.0, high = 600.0 }\n'))
    scenarios = [sweep.scenario(c) for c in sweep.cases]
    assert sorted(dict(s.robot.mpc)["n_hji_steps"] for s in scenarios) == [3, 3, 6, 6]
    assert all(400.0 <= dict(s.robot.mpc)["w_hji"] <= 600.0 for s in scenarios)
    refused(tmp_path, '"robot.mpc.n_hji_step" = [3]', r"'parameters.\"robot.mpc.n_hji_step\"' is not a key")
    refused(tmp_path, '"robot.mpc.n_hji_steps" = [-2]', r"robot\.mpc\.n_hji_steps")
    refused(tmp_path, '"robot.mpc.eps" = [0.1]', r"'parameters.\"robot.mpc.eps\"' is not a key")
