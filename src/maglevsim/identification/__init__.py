"""Identification: the quantities the paper could not pin down, fitted to a measured record.

:func:`identify` fits free quantities (:mod:`.quantities`: parameters or dotted paths into the
scenario) of the closed-loop model (:mod:`.model`) to a record by weighted nonlinear least
squares (:mod:`.fit`), and says what the record can and cannot determine (:mod:`.judgement`:
identifiability, covariance, 95 % intervals). The result (:mod:`.results`) is written by
:mod:`.files`.
"""

from .files import identification_summary, write_identification
from .fit import identify, noise_level
from .judgement import COND_LIMIT, EFFECT_LIMIT, SCREEN_STEP, IdentifiabilityWarning
from .quantities import FreeQuantity, free_quantity
from .results import Identification, QuantityEstimate

__all__ = ["IdentifiabilityWarning", "FreeQuantity", "QuantityEstimate", "Identification", "free_quantity", "identify",
           "write_identification", "identification_summary", "noise_level", "COND_LIMIT", "EFFECT_LIMIT",
           "SCREEN_STEP"]
