"""What the graspbo optimiser and workers both speak."""

from graspbo_common.errors import GraspboError
from graspbo_common.objective import Objective, ObjectiveError, load_objective
from graspbo_common.space import Parameter, ParameterError, ParameterSpace

__all__ = [
    "GraspboError",
    "Objective",
    "ObjectiveError",
    "Parameter",
    "ParameterError",
    "ParameterSpace",
    "load_objective",
]
