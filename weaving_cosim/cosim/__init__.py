"""SUMO co-simulation: SUMO drives the traffic and the human(s), the plugin drives the robot.

``run_scenario(scenario, out_dir=None, progress=False) -> RunResult`` (``loop``: the stepping loop;
``setup``: the checks before SUMO starts; ``sumo_io``: SUMO start, placement and reading; the log's columns
and the summary in ``weaving_cosim.runlog``); ``humans`` and ``components`` are the behaviour and
controller registries; ``load_network_map`` reads the road; networks are built by ``build_network``.
Names are imported on first use (``import weaving_cosim.cosim`` loads neither SUMO nor numba).
"""

import importlib

_NAMES = {"run_scenario": "loop", "RunResult": "loop", "write_outputs": "loop", "build_network": "network",
          "DrivableArea": "road", "NetworkMap": "road", "load_network_map": "road", "SumoStartError": "sumo_io",
          "to_sumo_pose": "sumo_io", "from_sumo_pose": "sumo_io"}
__all__ = [*_NAMES, "WeavingRoad"]


def __getattr__(name):
    if name == "WeavingRoad":
        from ..road import WeavingRoad

        return WeavingRoad
    if name in _NAMES:
        return getattr(importlib.import_module(f".{_NAMES[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
