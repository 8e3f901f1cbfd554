"""Guideway monitoring: joint steps and rail profiles from onboard gap, current and
acceleration signals; the established baseline (double integration), a model-based estimator
built on the closed loop, and scoring against ground truth."""

from ..records import CHANNELS, Record
from .baseline import estimate_double_integration
from .estimate import Estimate, StepEstimate
from .model import estimate_model
from .score import Score, score_dir

METHODS = {"model": estimate_model, "double-integration": estimate_double_integration}

__all__ = ["Estimate", "StepEstimate", "Record", "estimate_model", "estimate_double_integration",
           "CHANNELS", "METHODS", "Score", "score_dir"]
