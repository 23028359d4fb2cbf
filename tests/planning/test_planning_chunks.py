"""The scoring kernels on several threads (``PlannerSettings.threads``): each chunk of candidates starts
from scratch, the work shared along the action tree is exact, so every split gives the same bits, and the
planner the same plan."""

import numpy as np
import pytest

import weaving_cosim.planning.planner as planner_module
from weaving_cosim.planning import InteractionPlanner, PlannerSettings
from weaving_cosim.planning.chunks import chunk_bounds
from weaving_cosim.road import WeavingRoad

ROAD = WeavingRoad((0.0, 3.7, 7.4), 3.7, 0.0, 1e6)


@pytest.mark.parametrize("n, chunks, align", [(4096, 2, 512), (4096, 3, 8), (4096, 7, 1), (10, 4, 8), (5, 9, 1)])
def test_chunk_bounds_cover_the_candidates(n, chunks, align):
    b = np.array(chunk_bounds(n, chunks, align))
    assert b[0] == 0 and b[-1] == n and (np.diff(b) > 0).all() and b.size - 1 <= chunks
    assert (b[1:-1] % align == 0).all()
    if n >= chunks * align:
        assert b.size - 1 == chunks


def scene(rng, t):
    """Robot in the middle lane, the designated human beside it, 20 traffic cars in three lanes within 50 m."""
    robot = [8.0 * t, 3.7 + 0.3 * rng.standard_normal(), 0.0, 8.0, 0.0, 0.0]
    human = [8.0 * t + 4.0 * rng.standard_normal(), 7.4, 0.0, 8.0 + 0.5 * rng.standard_normal()]
    cars = [[8.0 * t + x + rng.standard_normal(), 3.7 * (i % 3), 0.0, 8.5 + rng.uniform(-1.5, 1.5)]
            for i, x in enumerate(np.linspace(-50.0, 50.0, 20)) if abs(x) > 6.0 or i % 3 != 1]
    return robot, [human] + cars, ["human"] + [f"car{i}" for i in range(len(cars))]


def test_any_number_of_chunks_scores_the_same_bits(monkeypatch):
    """Every scoring call of 12 replans (the designated human's tree with the crossover bonus, a conflicting
    car's, the constant-velocity pass) split into 2, 3 and 5 chunks on as many threads against one chunk."""
    checked = []

    def same_for_every_split(fn):
        def wrapped(*args):
            one = fn(*args[:-1], 1)
            for threads in (2, 3, 5):
                many = fn(*args[:-1], threads)
                assert all(np.array_equal(a, b) for a, b in zip(one, many)), fn.__name__
            checked.append(fn.__name__)
            return one
        return wrapped

    for name in ("score_interaction", "candidate_reward"):
        monkeypatch.setattr(planner_module, name, same_for_every_split(getattr(planner_module, name)))
    planner = InteractionPlanner(PlannerSettings(goal_lane=2), designated=["human"])
    rng = np.random.default_rng(3)
    for k in range(12):
        robot, cars, ids = scene(rng, 0.3 * k)
        planner.plan(0.3 * k, robot, cars, ROAD, ids)
    assert checked.count("candidate_reward") == 12 and checked.count("score_interaction") >= 12


def test_threads_give_the_same_plan():
    plans = []
    for threads in (1, 2):
        planner = InteractionPlanner(PlannerSettings(goal_lane=2, threads=threads), designated=["human"])
        rng = np.random.default_rng(5)
        out = []
        for k in range(6):
            robot, cars, ids = scene(rng, 0.3 * k)
            nominal = planner.plan(0.3 * k, robot, cars, ROAD, ids)
            out.append((planner.last_info.actions, planner.last_info.value, nominal.y.tobytes()))
        plans.append(out)
    assert plans[0] == plans[1]


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_threads_must_be_a_positive_int(bad):
    with pytest.raises(ValueError, match="PlannerSettings.threads must be an int >= 1"):
        PlannerSettings(threads=bad)


def test_a_forked_child_scores_on_its_own_threads():
    """The batch fork server runs a case before it forks its workers: a child inherits none of the parent's
    pool threads, so it must start its own (``chunks._pool_key``) instead of waiting on them forever."""
    import os
    import signal

    from weaving_cosim.planning import chunks

    hits = []
    kernel = lambda c0, c1, out: out.append((c0, c1))  # noqa: E731 (runs on the pool's threads too)
    chunks.run_chunks(kernel, 100, 2, 1, (hits,))
    assert sorted(hits) == [(0, 50), (50, 100)]
    pid = os.fork()
    if pid == 0:  # the child: exit status 0 only if both chunks ran, killed by SIGALRM if it hangs
        signal.alarm(30)
        child = []
        chunks.run_chunks(kernel, 100, 2, 1, (child,))
        os._exit(0 if sorted(child) == [(0, 50), (50, 100)] else 1)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
