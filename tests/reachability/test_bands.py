"""Speed bands: box extents against braking physics, the banded value function's routing, the hysteresis,
the x-face check and a real (tiny) band-set build."""

from __future__ import annotations

import math

import numpy as np
import pytest

from weaving_cosim.reachability import off_grid
from weaving_cosim.reachability.banded import BandedValueFunction, BandSwitch, band_depths, select_bands
from weaving_cosim.reachability.bands import (BAND_SETS, BandResolution, CHASE_TIME, band_set, braking_closure,
                                              x_extent, x_face_check)
from weaving_cosim.reachability.solver import SolverSettings
from weaving_cosim.reachability.value_function import ValueFunction
from weaving_cosim.vehicles.params import X1, X1_HUMAN

B_R = min(-X1.fx_min / X1.mass, X1.mu * X1.g)
B_H = X1_HUMAN.a_max


def test_braking_closure_closed_forms():
    # both stop within the horizon: the difference of the stopping distances
    assert braking_closure(40.0, 28.0, 10.0) == pytest.approx(40 ** 2 / (2 * B_R) - 28 ** 2 / (2 * B_H), abs=1e-3)
    # both still braking at T = 2 s: (Ux - v_H) T - (b_R - b_H) T^2 / 2
    assert braking_closure(40.0, 28.0, 2.0) == pytest.approx(12 * 2 - 0.5 * (B_R - B_H) * 4, abs=1e-6)
    # equal speeds: the robot brakes harder than the human, so it never closes
    assert braking_closure(30.0, 30.0, 5.0) == pytest.approx(0.0, abs=1e-9)
    assert B_R > B_H


@pytest.mark.parametrize("name", sorted(BAND_SETS))
def test_x_extent_covers_braking_distance_and_chase(name):
    for band in BAND_SETS[name].bands:
        (lo, hi), (vlo, vhi) = band.speeds, band.vh_speeds
        horizon = band.settings.horizon
        t = min(horizon, hi / B_R)  # the robot at its top Ux stops at hi / b_R; the human at its lowest earlier
        th = min(horizon, vlo / B_H)
        closed = hi * t - 0.5 * B_R * t ** 2 - (vlo * th - 0.5 * B_H * th ** 2)
        assert band.grid.hi[0] >= X1.length + closed - 1e-9
        # the fastest human closing on the slowest robot from behind
        assert band.grid.hi[0] >= X1.length + (vhi - lo) * min(horizon, CHASE_TIME) - 1e-9
        assert band.grid.lo[0] == -band.grid.hi[0]
        assert (band.grid.lo[3], band.grid.hi[3]) == band.speeds and (band.grid.lo[5], band.grid.hi[5]) == band.vh_speeds
        assert band.grid.spacing[0] <= BAND_SETS[name].bands[0].grid.spacing[0] * 1.5
        assert band.cross == (band.speeds != band.vh_speeds)
    top = BAND_SETS[name].diagonal[-1]
    assert top.speeds[0] <= 30.0 <= top.speeds[1]


@pytest.mark.parametrize("name", sorted(BAND_SETS))
def test_heading_and_yaw_axes_cover_the_friction_limited_states(name):
    for band in BAND_SETS[name].bands:
        lo, lo_both = band.speeds[0], min(band.speeds[0], band.vh_speeds[0])
        psi_half, r_half = band.grid.hi[2], band.grid.hi[6]
        assert band.grid.lo[2] == -psi_half and band.grid.lo[6] == -r_half
        assert r_half * lo >= min(1.0 * lo, X1.mu * X1.g)  # steady yaw rate mu g / Ux at the box's lowest Ux
        # the lateral speed the paper box holds at 12 m/s, for the slower of the two cars
        assert lo_both * math.sin(psi_half) >= min(lo_both, 12.0) - 1e-9
        assert psi_half <= math.pi / 2 and r_half <= 1.0
    first = BAND_SETS[name].bands[0].grid
    assert (first.hi[2], first.hi[6]) == (pytest.approx(math.pi / 2), 1.0)  # the paper's box at 1-12 m/s
    top = BAND_SETS[name].diagonal[-1].grid
    assert top.hi[2] < 0.5 and top.hi[6] < 0.45  # 28-40 m/s: +-0.44 rad, +-0.40 rad/s


def test_cross_boxes_add_files_and_leave_the_diagonal_bands_as_they_were():
    from weaving_cosim.reachability.band_build import band_path
    from weaving_cosim.reachability.bands import SLEW_SPEED_CROSS, SLEW_SPEED_RESOLUTION

    with_cross, without = BAND_SETS["bands-slew-speed"], band_set("bands-slew-speed", SLEW_SPEED_RESOLUTION)
    assert with_cross.diagonal == without.bands  # same grids, games, settings: the same cache files
    assert [band_path(with_cross, b).name for b in with_cross.diagonal] == [band_path(without, b).name for b in without.bands]
    cross = with_cross.bands[len(without.bands):]
    assert [b.label for b in cross] == ["10-22x20-32", "20-32x10-22"] and len(cross) == len(SLEW_SPEED_CROSS)
    assert cross[0].grid.hi[0] >= X1.length + (32.0 - 10.0) * CHASE_TIME  # a 32 m/s car closing on a 10 m/s robot
    assert cross[1].grid.hi[0] >= X1.length + braking_closure(32.0, 10.0, 2.0)  # a 32 m/s robot behind a 10 m/s car
    assert with_cross.speed_range == without.speed_range == (1.0, 40.0)
    ux, vh, n_diag = with_cross.boxes()
    # a robot at 15 m/s beside 27 m/s traffic, at 24 m/s behind a 17 m/s car from the ramp: only the cross boxes
    assert n_diag == 4 and select_bands([15.0, 24.0, 26.0], [27.0, 17.0, 27.0], ux, vh, n_diag).tolist() == [4, 5, 2]
    with pytest.raises(ValueError, match="two different indices"):
        band_set("bad", SLEW_SPEED_RESOLUTION, cross=((2, 2),))


def test_top_band_box_is_wider_than_the_paper_box():
    paper = BAND_SETS["bands-paper"]
    assert paper.bands[-1].grid.hi[0] > 40.0 > 15.0  # 40 m/s behind 28 m/s: 45 m to stop
    assert paper.bands[-1].grid.hi[0] == pytest.approx(x_extent((28.0, 40.0), 5.0))


def test_band_set_rejects_bands_without_room_for_the_hysteresis():
    res = BandResolution(10.0, (3, 3, 3, 3, 3, 3), SolverSettings(horizon=0.2))
    with pytest.raises(ValueError, match="overlap"):
        band_set("bad", res, ((1.0, 12.0), (11.5, 22.0)))


def _synthetic(edges=((1.0, 12.0), (10.0, 22.0), (20.0, 32.0), (28.0, 40.0)), delta_nodes: int = 0, cross=()):
    """Bands on tiny grids with V = offset_b + x_rel + 0.1 Ux (band b's offset 10 b; ``delta_nodes`` > 0: the
    8-D slew game's grids, V also + 0.5 delta; ``cross``: ``band_set``'s cross boxes, after the bands)."""
    res = BandResolution(10.0, (3, 3, 3, 3, 3, 3), SolverSettings(horizon=0.2), delta_nodes)
    bs = band_set("synthetic", res, edges, cross=cross)
    vfs = []
    for b, band in enumerate(bs.bands):
        s = band.grid.states()
        v = 10.0 * b + s[..., 0] + 0.1 * s[..., 3] + (0.5 * s[..., 7] if delta_nodes else 0.0)
        vfs.append(ValueFunction(band.grid, v))
    return BandedValueFunction(tuple(vfs), bs.edge, "synthetic")


def _pair(ux, vh, x=1.0):
    return np.array([x, 0.5, 0.1, ux, 0.0, vh, 0.0])


def test_banded_value_equals_the_single_band_value_inside_one_band():
    vf = _synthetic()
    for b, speed in ((0, 5.0), (1, 16.0), (2, 25.0), (3, 36.0)):
        x = np.stack([_pair(speed, speed + 0.7, x) for x in (-3.0, 0.0, 2.5)])
        q, ref = vf.evaluate(x), vf.bands[b].evaluate(x)
        np.testing.assert_array_equal(q.value, ref.value)
        np.testing.assert_array_equal(q.gradient, ref.gradient)
        assert (q.status == off_grid.IN_GRID).all()
        assert q.value[0] == pytest.approx(10 * b - 3.0 + 0.1 * speed)
    assert vf.speed_range == (1.0, 40.0)
    assert tuple(vf.bounds[3]) == (1.0, 40.0)


def _with_cross():
    """``_synthetic`` plus the cross boxes Ux 20-32 x v_H 28-40 (offset 40) and Ux 28-40 x v_H 20-32 (50)."""
    return _synthetic(cross=((2, 3), (3, 2)))


def test_cross_boxes_answer_only_the_pairs_no_diagonal_band_holds():
    plain, vf = _synthetic(), _with_cross()
    assert vf.n_diagonal == 4 and vf.speed_range == (1.0, 40.0)
    rng = np.random.default_rng(5)
    ux, vh = rng.uniform(1.0, 40.0, 3000), rng.uniform(1.0, 40.0, 3000)
    x = np.stack([_pair(u, v) for u, v in zip(ux, vh)])
    held = band_depths(ux, vh, plain.speeds).max(axis=1) > 0
    q0, q1 = plain.evaluate(x), vf.evaluate(x)
    np.testing.assert_array_equal(q1.value[held], q0.value[held])  # bit for bit the set without cross boxes
    np.testing.assert_array_equal(q1.status[held], q0.status[held])
    in_cross = ~held & (((ux > 20) & (ux < 32) & (vh > 28) & (vh < 40)) | ((ux > 28) & (ux < 40) & (vh > 20) & (vh < 32)))
    assert in_cross.sum() > 100
    # in the grid with the cross boxes; clamped (within one speed spacing, 6 m/s here) or unverified without
    assert (q1.status[in_cross] == off_grid.IN_GRID).all() and (q0.status[in_cross] != off_grid.IN_GRID).all()
    fast_human = in_cross & (vh > ux)
    np.testing.assert_allclose(q1.value[fast_human], 40.0 + x[fast_human, 0] + 0.1 * ux[fast_human])
    # pairs neither holds are still flagged
    q = vf.evaluate(np.stack([_pair(5.0, 30.0), _pair(30.0, 50.0)]))
    assert not off_grid.usable(q.status).any()


def test_hysteresis_into_and_out_of_a_cross_box_switches_once_each_way():
    tracked = _with_cross().tracked()
    vh = np.r_[np.linspace(30.0, 34.0, 81), np.linspace(34.0, 27.0, 141)] + 0.05 * np.sin(np.arange(222) * 2.1)
    held = []
    for v in vh:  # the robot at 24 m/s, the human speeding past the 20-32 band's top and back
        q = tracked.evaluate(_pair(24.0, v)[None])
        assert q.status[0] == off_grid.IN_GRID
        held.append(tracked.switch.current[0])
    assert held[0] == 2 and 4 in held and held[-1] == 2
    assert tracked.switch.switches == 2  # into the cross box at the 32 m/s face, back only below 28.5 m/s
    assert vh[held.index(4)] >= 32.0 and vh[len(held) - 1 - held[::-1].index(4)] < 28.5 + 0.1


def test_a_banded_value_function_needs_its_diagonal_bands_first():
    vf = _with_cross()
    with pytest.raises(ValueError, match="then any cross boxes"):
        BandedValueFunction((vf.bands[4],) + vf.bands[:4])


def test_memoryless_choice_is_the_deepest_band():
    speeds = _synthetic().speeds
    assert select_bands([11.4, 10.6, 30.5, 29.5], [11.4, 10.6, 30.5, 29.5], speeds).tolist() == [1, 0, 3, 2]


def test_pair_that_no_band_holds_is_flagged_not_in_grid():
    vf = _synthetic()
    q = vf.evaluate(np.stack([_pair(5.0, 30.0), _pair(30.0, 50.0)]))
    assert (q.status != off_grid.IN_GRID).all()
    assert not off_grid.usable(q.status).any()  # 13+ m/s beyond a band: beyond the one-spacing trust margin


def test_hysteresis_does_not_chatter_at_a_band_edge():
    vf = _synthetic()
    rng = np.random.default_rng(3)
    for centre in (11.5, 12.0, 10.5, 10.0, 11.0):  # switch points, the band faces and the tie of the depths
        ux = centre + 0.3 * np.sin(np.arange(400) * 0.7) + 0.05 * rng.standard_normal(400)
        tracked = vf.tracked()
        bands = [int(vf.evaluate(_pair(u, 11.0)[None], None).value[0] // 10) for u in ux]
        held = []
        for u in ux:
            tracked.evaluate(_pair(u, 11.0)[None])
            held.append(tracked.switch.current[0])
        assert tracked.switch.switches <= 1, centre
        assert np.count_nonzero(np.diff(held)) <= 1
        if centre == 11.0:  # without memory the tie point chatters
            assert np.count_nonzero(np.diff(bands)) > 10


def test_hysteresis_switches_once_each_way_and_per_pair():
    switch = BandSwitch(np.array([[1.0, 12.0], [10.0, 22.0]]), 0.5)
    up = np.linspace(9.0, 13.0, 81)
    got = [int(switch.select([u, 5.0], [11.0, 5.0], ["a", "b"])[0]) for u in np.r_[up, up[::-1]]]
    assert got[0] == 0 and max(got) == 1 and got[-1] == 0
    first_up = np.r_[up, up[::-1]][got.index(1)]
    back = np.r_[up, up[::-1]][len(got) - 1 - got[::-1].index(1)]
    assert first_up == pytest.approx(11.5, abs=0.06) and back == pytest.approx(10.5, abs=0.06)
    assert switch.current["b"] == 0 and switch.switches == 2
    switch.forget(["a"])
    assert "a" not in switch.current


def test_tracked_view_checks_keys():
    tracked = _synthetic().tracked()
    with pytest.raises(ValueError, match="one pair per state row"):
        tracked.evaluate(np.stack([_pair(5, 5), _pair(6, 6)]), keys=["only-one"])


def test_x_face_check_measures_the_unsafe_set_at_the_faces():
    bs = band_set("synthetic", BandResolution(10.0, (3, 3, 3, 3, 3, 3), SolverSettings(horizon=0.2)))
    grid = bs.bands[0].grid
    x = grid.states()[..., 0]
    inside = x_face_check(np.abs(x) - 5.0, grid)  # unsafe for |x| <= 5
    nodes = grid.axis(0)
    unsafe = nodes[np.abs(nodes) <= 5.0]
    assert inside["ok"] and inside["low"]["unsafe_distance_m"] == pytest.approx(unsafe.min() - nodes[0])
    assert inside["high"]["unsafe_distance_m"] == pytest.approx(nodes[-1] - unsafe.max())
    touching = x_face_check(x + grid.hi[0] - 0.1, grid)  # unsafe at the low face only
    assert not touching["ok"] and touching["low"]["unsafe_fraction"] == 1.0 and touching["high"]["unsafe_fraction"] == 0.0


@pytest.mark.slow
def test_tiny_band_set_builds_caches_and_loads(tmp_path):
    from weaving_cosim.reachability.band_build import build_band_set, load_band_set

    tiny = band_set("bands-tiny", BandResolution(10.0, (5, 5, 3, 3, 3, 3), SolverSettings(horizon=0.2, tol=None)),
                    cross=((2, 3),))
    records = build_band_set(tiny, cache_dir=tmp_path, progress=False)
    assert [r["band"] for r in records] == ["1-12", "10-22", "20-32", "28-40", "20-32x28-40"]
    assert len({r["path"] for r in records}) == 5 and not any(r["cached"] for r in records)
    again = build_band_set(tiny, cache_dir=tmp_path, progress=False)
    assert all(r["cached"] for r in again)
    vf = load_band_set(tiny, cache_dir=tmp_path, build=False)
    x = _pair(35.0, 34.0, 0.0)  # only the top band holds both speeds
    assert vf.evaluate(x).value == pytest.approx(vf.bands[3].evaluate(x).value)
    x = _pair(24.0, 34.0, 0.0)  # only the cross box holds them
    q = vf.evaluate(x)
    assert q.value == pytest.approx(vf.bands[4].evaluate(x).value) and q.status == off_grid.IN_GRID
    assert vf.params == X1
    residual = load_band_set(tiny, cache_dir=tmp_path, build=False, interpolation="residual")
    assert {b.interpolation for b in residual.bands} == {"residual"} and vf.bands[0].interpolation == "multilinear"


@pytest.mark.parametrize("delta_nodes", [0, 3])
def test_safe_mpc_runs_on_the_tracked_banded_value_function_at_highway_speed(delta_nodes):
    from weaving_cosim.control import NominalTrajectory, SafeMPC

    vf = _synthetic(delta_nodes=delta_nodes)
    tracked = vf.tracked()
    assert tracked.ndim == vf.ndim == 7 + (delta_nodes > 0)
    ctrl = SafeMPC(tracked, NominalTrajectory.arc(30.0, 0.01, 5.0))
    human = [2.0, 0.5, 0.1, 29.0]  # Ux 30, v_H 29: deeper in band 20-32 (depth 2) than in 28-40 (depth 1)
    _, info = ctrl.step([0, 0, 0, 30.0, 0, 0], [human], 0.0)
    x = [2.0, 0.5, 0.1, 30.0, 0.0, 29.0, 0.0]
    if delta_nodes:  # the 8-D state holds the steering applied before this step (the arc's steady state)
        delta = (X1.wheelbase + X1.understeer_gradient() * 30.0 ** 2) * 0.01
        x.append(delta)
        assert 0.02 < delta < 0.05
    expected = vf.bands[2].evaluate(np.array([x])).value[0]
    assert info.values[0] == pytest.approx(expected)
    assert info.grid_status[0] == off_grid.IN_GRID and tracked.switch.current == {0: 2}


def test_band_sets_carry_their_game():
    from weaving_cosim.reachability.band_build import band_path
    from weaving_cosim.reachability.slew_game import SlewGame

    medium = BAND_SETS["bands-slew-medium"]
    for band in medium.bands:
        assert isinstance(band.game, SlewGame) and band.game.steer_terms and band.grid.ndim == 8
        assert band.grid.spacing[0] <= 2.5 + 1e-9 and band.grid.spacing[1] == pytest.approx(10 / 12)
    assert not any(b.game.steer_terms or isinstance(b.game, SlewGame) for b in BAND_SETS["bands-cheap"].bands)
    # the game is part of the cache key: the same boxes without the steer terms are another file
    plain = band_set("bands-slew-medium", BandResolution(2.5, (13, 7, 5, 5, 5, 5), medium.bands[0].settings, 5))
    assert plain.bands[0].grid == medium.bands[0].grid
    assert band_path(plain, plain.bands[0]).name != band_path(medium, medium.bands[0]).name
