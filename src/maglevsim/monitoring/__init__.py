"""Guideway monitoring: joint steps and rail profiles from onboard gap, current and
acceleration signals; the established baseline (double integration), the full-band model-based
smoother (:mod:`.smoother`, method ``model``), the matched-filter step estimator (method
``template``), any other estimator as a plug-in (:mod:`.plugins`), and scoring
against ground truth."""

from ..records import CHANNELS, Record
from .baseline import estimate_double_integration
from .calibrate import Calibration          # the function: maglevsim.monitoring.calibrate.calibrate
from .estimate import Estimate, StepEstimate
from .model import estimate_model
from .smoother import estimate_smoother
from .plugins import METHODS, PluginError, resolve_method
from .score import Score, score_dir

__all__ = ["Estimate", "StepEstimate", "Record", "estimate_model", "estimate_smoother", "estimate_double_integration",
           "CHANNELS", "METHODS", "PluginError", "resolve_method", "Score", "score_dir", "Calibration"]
