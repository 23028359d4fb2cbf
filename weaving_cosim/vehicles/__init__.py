"""Vehicle models: parameters, Fiala tires, bicycle (global and path frames), human unicycle, RK4."""

from .bicycle import Bicycle, PathBicycle
from .integrate import rk4, simulate
from .params import GRAVITY, X1, X1_HUMAN, HumanLimits, VehicleParams
from .tires import fiala_lateral_force
from .unicycle import Unicycle

__all__ = ["Bicycle", "PathBicycle", "Unicycle", "VehicleParams", "HumanLimits", "X1", "X1_HUMAN",
           "GRAVITY", "fiala_lateral_force", "rk4", "simulate"]
