"""The highway-env versions this package is written against: the shield (``shield``), the highway-env
backend (``cosim.highway_backend``, ``cosim.highway_traffic``) and its renderer (``cosim.highway_render``)
use its internals (``Road.step``, ``RoadNetwork.next_lane``, ``IDMVehicle``, ``ActionType.act``,
``RoadGraphics``), which change between minor versions."""

from __future__ import annotations

SUPPORTED_VERSIONS = ("1.12",)
"""Supported highway-env minor versions."""


def check_version(user: str, version: str | None = None) -> None:
    """ValueError naming the supported versions unless highway-env ``version`` (default: the installed one)
    is one of ``SUPPORTED_VERSIONS``; ``user`` names what needs it in the message."""
    if version is None:
        import highway_env

        version = highway_env.__version__
    if ".".join(str(version).split(".")[:2]) not in SUPPORTED_VERSIONS:
        raise ValueError(f"{user} supports highway-env {', '.join(v + '.x' for v in SUPPORTED_VERSIONS)}; "
                         f"found highway-env {version}")
