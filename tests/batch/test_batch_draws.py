"""Randomised sweep parameters ([random] tables): reproducible per seed, different across seeds, clear errors."""

from pathlib import Path

import pytest

from weaving_cosim.batch import load_sweep
from weaving_cosim.batch.draws import parse_draw
from weaving_cosim.batch.sweep import case_dict

BASE = Path(__file__).resolve().parents[1] / "data" / "batch_base.toml"


def write_sweep(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(f'name = "t"\nbase = "{BASE}"\n' + body)
    return path


RANDOM = '''seeds = [1, 2, 3, 4]
[parameters]
"robot.controller" = ["tracking", "safe"]
"humans.0.behaviour" = ["careless", "aggressive"]
[random]
"humans.0.position" = { dist = "uniform", low = 430.0, high = 450.0 }
"humans.0.params.drift_time" = { dist = "normal", mean = 6.0, std = 2.0, low = 3.0, high = 10.0 }
"humans.0.params.period" = { dist = "choice", values = [1.5, 3.0, 6.0] }
'''


def _drawn(case) -> dict:
    return dict(case.draws)


def test_two_seeds_draw_different_values_and_the_same_seed_the_same(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, RANDOM))
    again = load_sweep(write_sweep(tmp_path, RANDOM))
    assert [c.case_id for c in sweep.cases] == [c.case_id for c in again.cases]
    assert [c.draws for c in sweep.cases] == [c.draws for c in again.cases]
    by_seed = {}
    for case in sweep.cases:  # every cell of the grid gets the same draws for one seed (cells pair on seed)
        assert by_seed.setdefault(case.seed, case.draws) == case.draws
    positions = [_drawn(sweep.cases[0])["humans.0.position"]] + [dict(by_seed[s])["humans.0.position"] for s in (2, 3, 4)]
    assert len(set(positions)) == 4 and all(430.0 <= p <= 450.0 for p in positions)
    assert all(3.0 <= dict(d)["humans.0.params.drift_time"] <= 10.0 for d in by_seed.values())


def test_drawn_values_reach_the_scenario_and_foreign_behaviour_parameters_are_dropped(tmp_path):
    sweep = load_sweep(write_sweep(tmp_path, RANDOM))
    for case in sweep.cases:
        scenario = sweep.scenario(case)
        human = scenario.humans[0]
        assert human.position == _drawn(case)["humans.0.position"]
        params = dict(human.params)
        if human.behaviour == "careless":
            assert params["drift_time"] == _drawn(case)["humans.0.params.drift_time"] and "period" not in params
        else:
            assert params["period"] == _drawn(case)["humans.0.params.period"] and "drift_time" not in params
        assert case_dict(sweep.base, case)["seed"] == case.seed
        assert case.to_json()["draws"] == [list(kv) for kv in case.draws]


def test_adding_a_random_key_leaves_the_other_draws_unchanged(tmp_path):
    one = load_sweep(write_sweep(tmp_path, RANDOM))
    more = load_sweep(write_sweep(tmp_path, RANDOM + '"humans.0.speed" = { dist = "uniform", low = 8.0, high = 10.0 }\n'))
    for a, b in zip(one.cases, more.cases):
        assert _drawn(b)["humans.0.position"] == _drawn(a)["humans.0.position"]


def test_without_random_keys_case_ids_are_unchanged(tmp_path):
    from weaving_cosim.batch.sweep import case_id

    sweep = load_sweep(write_sweep(tmp_path, 'seeds = [5]\n[parameters]\n"robot.controller" = ["safe"]\n'))
    assert sweep.cases[0].draws == ()
    assert sweep.cases[0].case_id == case_id((("robot.controller", "safe"),), 5)


@pytest.mark.parametrize("spec, message", [
    ('{ dist = "uniform", low = 5.0, high = 1.0 }', "needs low <= high"),
    ('{ dist = "uniform", low = 1.0, high = 1.0 }', "uniform needs low < high"),
    ('{ dist = "gamma", low = 1.0 }', "unknown dist 'gamma'"),
    ('{ dist = "normal", mean = 1.0 }', "missing std"),
    ('{ dist = "normal", mean = 20.0, std = 1.0, low = 0.0, high = 10.0 }', "outside [low, high]"),
    ('{ dist = "choice", values = [] }', "non-empty list"),
    ('{ dist = "uniform", low = 1.0, high = 2.0, mean = 3.0 }', "has no field 'mean'"),
    ('[1.0, 2.0]', "must be a table with a 'dist' field"),
])
def test_bad_distributions_name_the_sweep_key(tmp_path, spec, message):
    path = write_sweep(tmp_path, f'[random]\n"humans.0.speed" = {spec}\n')
    with pytest.raises(ValueError) as err:
        load_sweep(path)
    assert str(path) in str(err.value) and "random.\"humans.0.speed\"" in str(err.value) and message in str(err.value)


def test_a_drawn_value_the_schema_refuses_names_the_case(tmp_path):
    path = write_sweep(tmp_path, '[random]\n"humans.0.speed" = { dist = "uniform", low = 41.0, high = 99.0 }\n')
    with pytest.raises(ValueError, match="humans.0.speed"):  # above the top speed band (40 m/s)
        load_sweep(path)


def test_random_and_parameters_on_one_key_or_an_unknown_key_are_refused(tmp_path):
    with pytest.raises(ValueError, match="also in \\[parameters\\]"):
        load_sweep(write_sweep(tmp_path, '[parameters]\n"humans.0.speed" = [8.0]\n[random]\n'
                                         '"humans.0.speed" = { dist = "uniform", low = 8.0, high = 9.0 }\n'))
    with pytest.raises(ValueError, match="not a key of the scenario schema"):
        load_sweep(write_sweep(tmp_path, '[random]\n"robot.wings" = { dist = "uniform", low = 8.0, high = 9.0 }\n'))


def test_integers_include_both_ends():
    draw = parse_draw("robot.lane", {"dist": "integers", "low": 0, "high": 1}, "s.toml")
    assert {draw.sample(seed) for seed in range(40)} == {0, 1}
