"""Validation of the model against a measured record: the comparison, its metrics, its report."""

from .compare import TimeBase, Validation, model_signals, time_base, validate
from .metrics import OFFSETS, ChannelFit, channel_fit, estimate_time_shift, fit_percent, shifted
from .report import FIGURES, validation_summary, write_validation

__all__ = ["ChannelFit", "Validation", "TimeBase", "time_base", "model_signals", "fit_percent", "channel_fit",
           "estimate_time_shift", "shifted", "validate", "write_validation", "validation_summary", "FIGURES",
           "OFFSETS"]
