"""Vehicle models: parameters and actuator limits (``params``), Fiala tires, bicycle (global and path frames;
the front slip once, ``bicycle.front_slip_tan``), human unicycle, RK4 (``integrate``) and the compiled
one-step RK4 of the bicycle and unicycle used by the co-simulation (``compiled``)."""

from .bicycle import Bicycle, PathBicycle
from .integrate import rk4, simulate
from .params import GRAVITY, X1, X1_HUMAN, HumanLimits, VehicleParams
from .tires import fiala_lateral_force
from .unicycle import Unicycle

__all__ = ["Bicycle", "PathBicycle", "Unicycle", "VehicleParams", "HumanLimits", "X1", "X1_HUMAN",
           "GRAVITY", "fiala_lateral_force", "rk4", "simulate"]
