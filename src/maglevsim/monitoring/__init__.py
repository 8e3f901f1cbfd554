"""Guideway monitoring: joint steps and rail profiles from onboard gap, current and
acceleration signals; the established baseline (double integration), a model-based estimator
built on the closed loop, any other estimator as a plug-in (:mod:`.plugins`), and scoring
against ground truth."""

from ..records import CHANNELS, Record
from .baseline import estimate_double_integration
from .calibrate import Calibration, calibrate
from .estimate import Estimate, StepEstimate
from .model import estimate_model
from .plugins import METHODS, PluginError, resolve_method
from .score import Score, score_dir

__all__ = ["Estimate", "StepEstimate", "Record", "estimate_model", "estimate_double_integration",
           "CHANNELS", "METHODS", "PluginError", "resolve_method", "Score", "score_dir", "Calibration", "calibrate"]
