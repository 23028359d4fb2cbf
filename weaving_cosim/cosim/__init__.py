"""SUMO co-simulation: SUMO drives the traffic and the human(s), the plugin drives the robot.

``run_scenario(scenario, out_dir=None, progress=False) -> RunResult`` (log columns and summary keys in
``weaving_cosim.cosim.loop``); ``WeavingRoad`` and ``load_network_map`` describe the road; networks are
built by ``build_network``.
"""

from .loop import RunResult, run_scenario, write_outputs
from .network import build_network
from .road import DrivableArea, NetworkMap, WeavingRoad, load_network_map
from .sumo_io import SumoStartError, from_sumo_pose, to_sumo_pose

__all__ = ["run_scenario", "RunResult", "write_outputs", "build_network", "WeavingRoad", "DrivableArea",
           "NetworkMap", "load_network_map", "SumoStartError", "to_sumo_pose", "from_sumo_pose"]
