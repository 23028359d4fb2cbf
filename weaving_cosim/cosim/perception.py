"""Perception noise: the robot sees a human through a Kalman filter on noisy position measurements
(the paper's RC-car experiment, positions from motion capture).

Constant-velocity model per axis, state (x, y, vx, vy), white-acceleration process noise of spectral
density q [m^2/s^3 = (m/s^2)^2 s]:  F = [[I, dt I], [0, I]],
Q = q [[dt^3/3 I, dt^2/2 I], [dt^2/2 I, dt I]],  measurement z = (x, y) + N(0, sigma^2 I).
The estimate handed to the controller is (x, y, atan2(vy, vx), |v|).  In the co-simulation a measurement
arrives after every SUMO step (10 Hz at 0.1 s) and the filter predicts at every controller step between.
"""

from __future__ import annotations

import math

import numpy as np


class PositionKalmanFilter:
    """Kalman filter of one human; ``predict(dt)``, ``update(z)``, ``estimate() -> (x, y, psi, v)``."""

    def __init__(self, human_state, noise_std: float, process_noise: float):
        if not noise_std > 0 or not process_noise > 0:
            raise ValueError(f"PositionKalmanFilter: noise_std and process_noise must be > 0, got "
                             f"{noise_std!r}, {process_noise!r}")
        x, y, psi, v = map(float, human_state)
        self.x = np.array([x, y, v * math.cos(psi), v * math.sin(psi)])
        self.P = np.diag([noise_std**2, noise_std**2, 1.0, 1.0])
        self.R = noise_std**2 * np.eye(2)
        self.q = process_noise**2
        self._psi = psi

    def predict(self, dt: float) -> None:
        F = np.eye(4)
        F[0, 2] = F[1, 3] = dt
        q = self.q
        Q = np.zeros((4, 4))
        Q[0, 0] = Q[1, 1] = q * dt**3 / 3.0
        Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = q * dt**2 / 2.0
        Q[2, 2] = Q[3, 3] = q * dt
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + Q

    def update(self, z) -> None:
        H = np.zeros((2, 4))
        H[0, 0] = H[1, 1] = 1.0
        S = H @ self.P @ H.T + self.R
        K = self.P @ H.T @ np.linalg.inv(S)
        self.x = self.x + K @ (np.asarray(z, dtype=float) - H @ self.x)
        self.P = (np.eye(4) - K @ H) @ self.P

    def estimate(self) -> tuple[float, float, float, float]:
        vx, vy = self.x[2], self.x[3]
        v = math.hypot(vx, vy)
        if v > 0.1:
            self._psi = math.atan2(vy, vx)
        return float(self.x[0]), float(self.x[1]), self._psi, v


class TrafficFilters:
    """The same perception model for the SUMO traffic in the context range: one ``PositionKalmanFilter`` per
    car, started at its first noisy measurement (with the heading and speed SUMO reports), updated with a
    noisy position after every SUMO step, dropped when the car leaves the range.  ``rng`` is the traffic's
    own stream, so the humans' measurement noise does not depend on the traffic."""

    def __init__(self, noise_std: float, process_noise: float, rng):
        self.noise_std, self.process_noise, self.rng = noise_std, process_noise, rng
        self.filters: dict[str, PositionKalmanFilter] = {}

    def update(self, traffic: np.ndarray, ids: list[str], predict_dt: float) -> None:
        """Measurements of ``traffic`` (n, 6) = x, y, psi, length, width, speed (``World.read``)."""
        filters = {}
        for row, vid in zip(traffic, ids):
            z = row[:2] + self.rng.normal(0.0, self.noise_std, 2)
            kf = self.filters.get(vid)
            if kf is None:
                kf = PositionKalmanFilter((z[0], z[1], row[2], row[5]), self.noise_std, self.process_noise)
            else:
                if predict_dt > 0:
                    kf.predict(predict_dt)
                kf.update(z)
            filters[vid] = kf
        self.filters = filters

    def predict(self, dt: float) -> None:
        for kf in self.filters.values():
            kf.predict(dt)

    def estimates(self, ids: list[str]) -> np.ndarray:
        """(n, 4) estimated (x, y, psi, v) of the cars ``ids`` (those of the last ``update``)."""
        return np.array([self.filters[vid].estimate() for vid in ids]).reshape(-1, 4)
