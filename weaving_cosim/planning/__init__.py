"""Probabilistic traffic-weaving interaction planner (the planner of Leung et al., section II "Technical Approach": intent model, action library, hindsight optimisation).

``InteractionPlanner(settings).plan(t, robot_state, human_states, road) -> NominalTrajectory``:
an intent-mixture human model with Bayesian intent filtering and plan-dependent reactions
(``human_model``, ``intent_filter``), the 4096-sequence action library (``actions``), the section-5
reward (``reward``), hindsight optimisation (``hindsight``), the split of the traffic into sampled and
constant-velocity cars (``traffic``) and calibration from co-simulation logs (``fit``).
"""

from .actions import ActionLibrary
from .fit import FitResult, fit_human_model
from .hindsight import hindsight_choice
from .human_model import INTENTS, HumanModelParams
from .planner import InteractionPlanner, PlanInfo, PlannerSettings
from .reward import RewardWeights

__all__ = ["ActionLibrary", "FitResult", "HumanModelParams", "INTENTS", "InteractionPlanner",
           "PlanInfo", "PlannerSettings", "RewardWeights", "fit_human_model", "hindsight_choice"]
