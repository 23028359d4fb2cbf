"""The interaction planner: intent-mixture human model + 4096-sequence action library + hindsight
optimisation, replanned every ply (0.3 s) from the current state with the committed action prepended.

Coordinates: the weaving section runs along +x, so road coordinates are s = x, lateral y (see
``weaving_cosim.road.WeavingRoad``).  Robot state is global (x, y, psi, Ux, Uy, r); humans are global (x, y, psi, v).
A human's history is keyed by ``human_ids[i]`` when given, else by its position i in the sequence.
Every observed car is a human to the planner; which ones it samples and which it only predicts at
constant velocity is ``traffic.select_cars`` (the constructor's ``designated`` names the scenario's humans).
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, field
from typing import Hashable, Sequence

import numpy as np

from ..control.trajectory import NominalTrajectory
from ..vehicles.params import X1
from .actions import ActionLibrary, candidate_commands, rollout
from .chunks import check_threads
from .hindsight import hindsight_choice
from .human_model import INTENTS, HumanModelParams, draw_samples, score_interaction
from .intent_filter import filter_each, transition_log_likelihoods
from .reward import RewardWeights, candidate_reward, crossover_weight
from .traffic import constant_velocity, select_cars
from ..road import WeavingRoad, as_road

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class PlannerSettings:
    """Settings of ``InteractionPlanner`` (SI units)."""

    actions: ActionLibrary = field(default_factory=ActionLibrary)
    reward: RewardWeights = field(default_factory=RewardWeights)
    human: HumanModelParams = field(default_factory=HumanModelParams)
    n_samples: int = 16
    """Human samples per decision."""
    horizon: float = 2.2
    """Length [s] of the output trajectory (>= the MPC horizon of ~2 s)."""
    goal_lane: int | None = None
    """Robot goal lane (index into the road's lane_y); None: the other lane of a two-lane road."""
    interaction_range: float = 60.0
    """Humans further than this along the road [m] are ignored."""
    lateral_range: float = 1.6
    """Humans further than this many lane widths laterally are ignored."""
    max_sampled: int = 2
    """Cars the intent model samples (designated humans first, then conflicting cars; ``traffic``); the
    other cars in range get the constant-velocity prediction."""
    traffic_samples: int = 4
    """Distinct samples of a sampled car that is not a designated human (SUMO traffic): joint sample j takes
    its sample j mod traffic_samples, at traffic_samples / n_samples of a human's scoring cost."""
    conflict_distance: float = 20.0
    """A car in a candidate lane conflicts when its centre comes this close [m] along the road within the
    horizon, at constant speeds (``traffic.conflicts``)."""
    min_transitions: int = 3
    """Observed transitions needed before the intent posterior replaces the prior."""
    max_gap: float = 1.0
    """An observation gap longer than this [s] restarts a human's history."""
    threads: int = 1
    """Threads scoring the candidates, each a contiguous chunk of them (``chunks``: the same plans for any
    count).  1 suits batch runs, whose worker processes already share out the cores; a single run on a machine
    with idle cores gains from more (BENCHMARKS.md, "The planner in traffic")."""
    length: float = X1.length
    width: float = X1.width
    seed: int = 0

    def __post_init__(self) -> None:
        if not isinstance(self.n_samples, int) or self.n_samples < 1:
            raise ValueError(f"PlannerSettings.n_samples must be an int >= 1, got {self.n_samples!r}")
        if not isinstance(self.min_transitions, int) or self.min_transitions < 1:
            raise ValueError(f"PlannerSettings.min_transitions must be an int >= 1, got {self.min_transitions!r}")
        if not isinstance(self.traffic_samples, int) or self.traffic_samples < 1:
            raise ValueError(f"PlannerSettings.traffic_samples must be an int >= 1, got {self.traffic_samples!r}")
        if not isinstance(self.max_sampled, int) or self.max_sampled < 1:
            raise ValueError(f"PlannerSettings.max_sampled must be an int >= 1, got {self.max_sampled!r}")
        try:
            check_threads(self.threads)
        except ValueError as exc:
            raise ValueError(f"PlannerSettings.{exc}") from None
        for name in ("horizon", "interaction_range", "lateral_range", "conflict_distance", "max_gap", "length",
                     "width"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"PlannerSettings.{name} must be > 0, got {v!r}")


@dataclass
class HumanTrack:
    """Observed history of one human (road frame) and its running intent posterior."""

    goal_y: float
    times: list = field(default_factory=list)
    states: list = field(default_factory=list)
    """(s, y, v, vy) per observation."""
    robot: list = field(default_factory=list)
    """Robot (s, y, v) at each observation."""
    posterior: np.ndarray | None = None
    """After the transitions observed before ``pending`` (``InteractionPlanner._filter`` folds those in)."""
    n_transitions: int = 0
    pending: list = field(default_factory=list)
    """Transitions not yet filtered, (dt, robot (s, y, v) and human state at the start, human state at the
    end, road): a car's posterior is needed only when it is sampled, so the filter runs then, on all of them
    in one log-likelihood call (``max_pending`` bounds the list)."""


@dataclass(frozen=True)
class PlanInfo:
    """What one ``plan`` call decided and why."""

    t: float
    actions: tuple[tuple[float, float], ...]
    """Chosen plies as (acceleration [m/s^2], lateral target y [m]), after the committed one."""
    committed: tuple[float, float]
    interacting: Hashable | None
    """Key of the first sampled car, the one the crossover bonus is about (None: no car in range)."""
    intent_posterior: dict[str, float]
    intent_source: str
    """Of the interacting car: 'filter', 'prior' (history too short) or 'none' (no car in range)."""
    sampled: tuple
    """Keys of the cars the intent model sampled (the interacting one first)."""
    obstacles: tuple
    """Keys of the cars in range given the constant-velocity prediction."""
    ignored: tuple
    value: float
    """Hindsight value of the chosen first ply."""
    n_excluded: int
    """Candidates dropped for colliding in more samples than the fewest-colliding one."""
    p_collision: float
    """Fraction of samples in which the chosen plan collides."""
    compute_time: float
    notes: tuple[str, ...]


def robot_road_state(robot_state) -> np.ndarray:
    """(s, y, v, vy, ay) of a global robot state (x, y, psi, Ux, Uy, r): velocity rotated into the road
    frame, lateral acceleration ~ centripetal Ux r cos(psi)."""
    x, y, psi, ux, uy, r = robot_state
    c, s = math.cos(psi), math.sin(psi)
    return np.array([x, y, ux * c - uy * s, ux * s + uy * c, ux * r * c])


def human_road_state(human_state) -> np.ndarray:
    """(s, y, v, vy) of a global human state (x, y, psi, v)."""
    x, y, psi, v = human_state
    return np.array([x, y, v * math.cos(psi), v * math.sin(psi)])


def to_nominal(t0: float, dt: float, s, y, v, vy, a, ay) -> NominalTrajectory:
    """NominalTrajectory of a road-frame plan sampled every ``dt`` (x = s since the road runs along +x):
    speed V = |(v, vy)|, tangential acceleration (v a + vy ay) / V, heading atan2(vy, v), curvature
    (v ay - vy a) / V^3, arc length by the trapezoid rule."""
    speed = np.hypot(v, vy)
    safe = np.maximum(speed, 1e-6)
    arc = np.concatenate([[0.0], np.cumsum(0.5 * (speed[1:] + speed[:-1]) * dt)])
    return NominalTrajectory(t=t0 + dt * np.arange(s.size), s=arc, v=speed, a=(v * a + vy * ay) / safe,
                             x=s, y=y, heading=np.arctan2(vy, np.maximum(v, 1e-6)),
                             curvature=np.where(speed > 1e-3, (v * ay - vy * a) / safe ** 3, 0.0))


class InteractionPlanner:
    """Probabilistic traffic-weaving planner.

    Call ``observe`` at every co-simulation step (more history, sharper intent estimates) and ``plan``
    whenever ``due(t)``; ``last_info`` describes the latest decision.
    """

    max_pending = 32
    """Pending transitions of a track (``HumanTrack.pending``) at which ``observe`` filters every track's."""

    def __init__(self, settings: PlannerSettings | None = None, road=None, goal_lane: int | None = None,
                 designated: Sequence[Hashable] | None = None) -> None:
        """``road`` (optional) is used when ``plan``/``observe`` get none; ``goal_lane`` overrides
        ``settings.goal_lane``; ``designated``: keys of the scenario's humans among the observed cars
        (the others are traffic, sampled only when they conflict; ``traffic``), None: every car is one."""
        self.settings = PlannerSettings() if settings is None else settings
        if not isinstance(self.settings, PlannerSettings):
            raise ValueError(f"settings must be a PlannerSettings, got {type(self.settings).__name__}")
        self._road = None if road is None else as_road(road)
        self._goal_override = goal_lane
        self._designated = None if designated is None else frozenset(designated)
        if goal_lane is not None and self._road is not None:
            self._road.check_lane(goal_lane, "goal_lane")
        self._rng = np.random.default_rng(self.settings.seed)
        self._tracks: dict[Hashable, HumanTrack] = {}
        self._committed: tuple[float, float] | None = None
        self._goal_lane: int | None = None
        self._start_lane: int | None = None
        self._last_plan_t: float | None = None
        self.last_info: PlanInfo | None = None
        self.trajectory: NominalTrajectory | None = None

    @property
    def replan_period(self) -> float:
        """Seconds between replans (one ply)."""
        return self.settings.actions.ply_dt

    def _road_of(self, road) -> WeavingRoad:
        if road is None:
            if self._road is None:
                raise ValueError("road must be given (to plan/observe or to InteractionPlanner(road=...))")
            return self._road
        return as_road(road)

    # ------------------------------------------------------------------ inputs
    @staticmethod
    def _inputs(t, robot_state, human_states, human_ids):
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t must be finite, got {t!r}")
        robot = np.asarray(robot_state, dtype=float)
        if robot.shape != (6,) or not np.isfinite(robot).all():
            raise ValueError(f"robot_state must be finite (x, y, psi, Ux, Uy, r), got {robot_state!r}")
        humans = np.asarray(human_states, dtype=float).reshape(-1, 4) if len(human_states) else np.empty((0, 4))
        if not np.isfinite(humans).all():
            raise ValueError(f"human_states must be finite (x, y, psi, v) rows, got {human_states!r}")
        keys = list(range(len(humans))) if human_ids is None else list(human_ids)
        if len(keys) != len(humans):
            raise ValueError(f"human_ids has {len(keys)} entries for {len(humans)} human states")
        return t, robot, humans, keys

    def _ensure_goal(self, road: WeavingRoad, robot_y: float, goal_lane) -> int:
        if self._start_lane is None:
            self._start_lane = road.lane_at(robot_y)
        goal = next((g for g in (goal_lane, self._goal_override, self.settings.goal_lane) if g is not None), None)
        if goal is None:
            if len(road.lane_y) != 2:
                raise ValueError(f"goal_lane must be given for a road with {len(road.lane_y)} lanes")
            goal = 1 - self._start_lane if self._goal_lane is None else self._goal_lane
        self._goal_lane = road.check_lane(goal, "goal_lane")
        return self._goal_lane

    def observe(self, t, robot_state, human_states, road=None, human_ids: Sequence[Hashable] | None = None) -> None:
        """Record one joint observation of every car (its intent posterior is updated when it is needed)."""
        t, robot, humans, keys = self._inputs(t, robot_state, human_states, human_ids)
        self._observe(t, robot, [human_road_state(h) for h in humans], keys, self._road_of(road))

    def _observe(self, t: float, robot, states, keys, road: WeavingRoad) -> None:
        """``observe`` with the cars' road states (s, y, v, vy) given."""
        rs = robot_road_state(robot)[:3]
        r_lane = road.lane_at(rs[1])
        p, full = self.settings.human, False
        for key, hs in zip(keys, states):
            tr = self._tracks.get(key)
            if tr is not None and tr.times and t - tr.times[-1] > self.settings.max_gap:
                tr = None
            if tr is None:
                goal = road.merge_target(road.lane_at(hs[1]), r_lane, self._goal_lane)
                tr = self._tracks[key] = HumanTrack(goal_y=road.lane_y[goal], posterior=p.prior_array())
            if tr.times and t <= tr.times[-1]:
                continue
            if tr.times:
                if tr.pending and tr.pending[-1][4] is not road:
                    self._filter([tr])  # one road per batch (its lane width)
                tr.pending.append((t - tr.times[-1], tr.robot[-1], tr.states[-1], hs, road))
                tr.n_transitions += 1
                full = full or len(tr.pending) >= self.max_pending
            tr.times.append(t)
            tr.states.append(hs)
            tr.robot.append(rs)
            del tr.times[:-2], tr.states[:-2], tr.robot[:-2]
        for key in [k for k, tr in self._tracks.items() if t - tr.times[-1] > self.settings.max_gap]:
            del self._tracks[key]
        if full:
            self._filter(self._tracks.values())

    def _filter(self, tracks) -> None:
        """Fold the pending transitions of ``tracks`` into their intent posteriors: per track one
        log-likelihood call, then the filter's recursion one transition at a time, the i-th transitions of
        all tracks together (``filter_each``): the posteriors of filtering every transition when observed."""
        tracks = [tr for tr in tracks if tr.pending]
        p = self.settings.human
        lls = []
        for tr in tracks:
            own = np.array([rd.lane_y[rd.lane_at(h[1])] for _, _, h, _, rd in tr.pending])
            lls.append(transition_log_likelihoods(p, np.array([tr.pending[0][2]] + [x[3] for x in tr.pending]),
                                                  np.array([x[1] for x in tr.pending]),
                                                  np.array([x[0] for x in tr.pending]), own,
                                                  np.full(own.size, tr.goal_y), tr.pending[0][4].lane_width,
                                                  self.settings.length))
        for i in range(max((len(tr.pending) for tr in tracks), default=0)):
            rows = [n for n, tr in enumerate(tracks) if len(tr.pending) > i]
            post = filter_each(np.array([tracks[n].posterior for n in rows]), np.array([lls[n][i] for n in rows]),
                               np.array([tracks[n].pending[i][0] for n in rows]), p.switch_rate)
            for n, q in zip(rows, post):
                tracks[n].posterior = q
        for tr in tracks:
            tr.pending.clear()

    def due(self, t: float) -> bool:
        """Whether a replan is due at ``t`` (every ply, ``actions.ply_dt``)."""
        return self._last_plan_t is None or t - self._last_plan_t >= self.settings.actions.ply_dt - 1e-9

    # -------------------------------------------------------------------- plan
    def plan(self, t, robot_state, human_states, road=None, human_ids: Sequence[Hashable] | None = None,
             goal_lane: int | None = None) -> NominalTrajectory:
        """Replan from the current state: committed ply, then the hindsight-optimal ``n_plies`` plies,
        extended (a = 0, last lateral target) to ``horizon``.  Returns the nominal trajectory from t."""
        t0 = time.perf_counter()
        st, lib = self.settings, self.settings.actions
        t, robot, humans, keys = self._inputs(t, robot_state, human_states, human_ids)
        road = self._road_of(road)
        self._ensure_goal(road, robot[1], goal_lane)
        states = [human_road_state(h) for h in humans]
        self._observe(t, robot, states, keys, road)
        notes: list[str] = []
        r0 = robot_road_state(robot)
        targets = self._targets(road, r0[1])
        committed = self._committed if self._committed is not None else (0.0, targets[0])
        seq, accel, ytgt = candidate_commands(lib, committed, targets)
        traj = rollout(lib, r0, accel, ytgt)
        cars = select_cars(r0, np.array(states).reshape(-1, 4), keys, self._designated, road, targets, st)
        tracks = constant_velocity(np.array([hs for _, hs in cars.predicted]), lib.n_steps, lib.dt,
                                   (min(road.lane_y), max(road.lane_y)))
        tree = (lib.n_actions, lib.n_plies, lib.steps_per_ply)
        base, hit_cars = candidate_reward(st.reward, traj, road, road.lane_y[self._goal_lane], targets[0], lib.dt,
                                          committed[0], tracks, st.length, st.width, tree, st.threads)
        returns, collided = np.empty((st.n_samples, base.size)), np.empty((st.n_samples, base.size), dtype=bool)
        returns[:], collided[:] = base, hit_cars
        posterior, source = {}, "none"
        for n, (key, hs) in enumerate(cars.sampled):
            post, src = self._intent(key, notes)
            if n == 0:
                posterior, source = dict(zip(INTENTS, (float(x) for x in post))), src
            inter, hit = self._score_sampled(key, hs, post, traj, road, first=n == 0)
            if st.n_samples % len(inter):  # joint sample j takes the car's sample j mod its count
                rows = np.arange(st.n_samples) % len(inter)
                returns += inter[rows]
                collided |= hit[rows]
            else:
                np.add(returns.reshape(-1, *inter.shape), inter, out=returns.reshape(-1, *inter.shape))
                np.logical_or(collided.reshape(-1, *hit.shape), hit, out=collided.reshape(-1, *hit.shape))
        if cars.ignored:
            notes.append(f"ignored (out of range): {cars.ignored!r}")

        choice = hindsight_choice(returns, lib.n_actions, lib.n_plies, collided)
        plies = tuple((lib.action(a)[0], targets[lib.action(a)[1]]) for a in choice.actions)
        n_out = max(int(math.ceil(st.horizon / lib.dt - 1e-9)) - lib.n_steps, 0)
        _, acc1, yt1 = candidate_commands(lib, committed, targets, n_out, seq[choice.candidate])
        best = rollout(lib, r0, acc1, yt1)
        a_nodes = np.append(best.a[0], 0.0)
        nominal = to_nominal(t, lib.dt, best.s[0], best.y[0], best.v[0], best.vy[0], a_nodes, best.ay[0])

        self._committed = plies[0]
        self._last_plan_t = t
        self.trajectory = nominal
        self.last_info = PlanInfo(
            t=t, actions=plies, committed=committed, interacting=cars.sampled[0][0] if cars.sampled else None,
            intent_posterior=posterior, intent_source=source, sampled=tuple(k for k, _ in cars.sampled),
            obstacles=tuple(k for k, _ in cars.predicted), ignored=tuple(cars.ignored),
            value=float(choice.values[choice.actions[0]]), n_excluded=choice.n_excluded,
            p_collision=float(collided[:, choice.candidate].mean()), compute_time=time.perf_counter() - t0,
            notes=tuple(notes))
        return nominal

    def _targets(self, road: WeavingRoad, y: float) -> tuple[float, float]:
        """Lateral targets (own lane y, other lane y): the other lane is the neighbour toward the goal (or,
        in the goal lane, toward the start lane; else the nearest other lane)."""
        own = road.lane_at(y)
        other = road.neighbour_toward(own, self._goal_lane if own != self._goal_lane else self._start_lane)
        if other == own:
            other = road.neighbour_toward(own, int(np.argsort(np.abs(np.asarray(road.lane_y) - y))[1]))
        return road.lane_y[own], road.lane_y[other]

    def _intent(self, key, notes: list) -> tuple[np.ndarray, str]:
        """Intent posterior of the tracked car ``key`` and its source ('filter' or 'prior')."""
        st, tr = self.settings, self._tracks[key]
        if tr.n_transitions >= st.min_transitions:
            self._filter([tr])
            return tr.posterior, "filter"
        notes.append(f"human {key!r}: {tr.n_transitions} observed transition(s) < {st.min_transitions}; "
                     f"intent prior used")
        log.info(notes[-1])
        return st.human.prior_array(), "prior"

    def _score_sampled(self, key, hs, post, traj, road: WeavingRoad, first: bool):
        """Interaction reward and collided flags (n, C) of the sampled car ``key`` at road state ``hs``: its
        own draw of n samples (``n_samples``, or ``traffic_samples`` for a car that is not a designated
        human); the crossover bonus only for the ``first`` (interacting) car."""
        st, lib = self.settings, self.settings.actions
        human = self._designated is None or key in self._designated
        n = st.n_samples if human else min(st.traffic_samples, st.n_samples)
        samples = draw_samples(self._rng, post, n, lib.n_steps, st.human)
        lanes = (road.lane_y[road.lane_at(hs[1])], self._tracks[key].goal_y)
        cross = crossover_weight(st.reward, traj, road) if first else None
        return score_interaction(st.human, samples, hs, traj, cross, lanes, road.lane_width, st.length, st.width,
                                 lib.dt, st.reward, st.threads)
