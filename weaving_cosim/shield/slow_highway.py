"""``weaving-cosim/slow-highway-v0``: highway-env's ``HighwayEnv`` with its two fixed speeds as config keys,
``ego_speed`` (25 m/s there) and ``speed_limit`` (30 m/s there; the IDM traffic starts at 0.7-0.8 of it and
never targets more), so that the whole scene can lie inside a value function's speed range (1-12 m/s).
Defaults: 3 lanes, 20 vehicles, 20 Hz simulation, 2 Hz policy, 20 s episodes, meta-action target speeds
6, 8, 10 m/s.
"""

from __future__ import annotations

from highway_env import utils
from highway_env.envs.highway_env import HighwayEnv
from highway_env.road.road import Road, RoadNetwork

ENV_ID = "weaving-cosim/slow-highway-v0"


class SlowHighwayEnv(HighwayEnv):
    """``HighwayEnv`` with config keys ``ego_speed`` and ``speed_limit`` [m/s] (module docstring)."""

    @classmethod
    def default_config(cls) -> dict:
        config = super().default_config()
        utils.update_config(config, {
            "action": {"type": "DiscreteMetaAction", "target_speeds": [6.0, 8.0, 10.0]},
            "lanes_count": 3, "vehicles_count": 20, "duration": 20, "simulation_frequency": 20,
            "policy_frequency": 2, "ego_speed": 8.0, "speed_limit": 12.0, "reward_speed_range": [6.0, 12.0]})
        return config

    def _create_road(self) -> None:
        self.road = Road(network=RoadNetwork.straight_road_network(self.config["lanes_count"],
                                                                   speed_limit=self.config["speed_limit"]),
                         np_random=self.np_random, record_history=self.config["show_trajectories"],
                         neighbour_vehicles_connected_lanes=self.config["neighbour_vehicles_connected_lanes"])

    def _create_vehicles(self) -> None:
        super()._create_vehicles()
        for vehicle in self.controlled_vehicles:
            vehicle.speed = float(self.config["ego_speed"])
            if hasattr(vehicle, "speed_to_index"):  # MDPVehicle: its cruise set-point follows
                vehicle.speed_index = vehicle.speed_to_index(vehicle.speed)
                vehicle.target_speed = vehicle.index_to_speed(vehicle.speed_index)


def register() -> None:
    """Register ``ENV_ID`` with gymnasium (idempotent)."""
    from gymnasium.envs.registration import register as gym_register, registry

    if ENV_ID not in registry:
        gym_register(id=ENV_ID, entry_point=f"{__name__}:SlowHighwayEnv")
