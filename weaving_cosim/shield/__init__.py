"""A gymnasium safety shield for highway-env: ``SafetyShield(env, value_function)`` (``wrapper``) runs the
ego of a supported environment (``support``) on the X1 bicycle under SafeMPC + HJI, tracking the agent's
action as its reference.  ``weaving-cosim/slow-highway-v0`` (``slow_highway``) is highway-v0 with its
speeds as config keys; importing this package registers it.

Needs highway-env (``import weaving_cosim.shield`` imports it).
"""

from ..highway_version import SUPPORTED_VERSIONS
from .slow_highway import ENV_ID, SlowHighwayEnv, register
from .support import SUPPORTED_ENVS, check_env, speed_range
from .wrapper import SafetyShield, ShieldSettings, size_margin

register()

__all__ = ["ENV_ID", "SUPPORTED_ENVS", "SUPPORTED_VERSIONS", "SafetyShield", "ShieldSettings", "SlowHighwayEnv",
           "check_env", "register", "size_margin", "speed_range"]
