"""weaving_cosim: SUMO co-simulation of a safety-assured autonomous car in highway weaving.

The robot runs an MPC tracking controller constrained by a Hamilton-Jacobi-Isaacs value function
(Leung, Schmerling et al., "On Infusing Reachability-Based Safety Assurance within Probabilistic
Planning Frameworks for Human-Robot Vehicle Interactions").
"""

from ._numba_cache import configure_numba_cache

__version__ = "0.1.0"

configure_numba_cache()
