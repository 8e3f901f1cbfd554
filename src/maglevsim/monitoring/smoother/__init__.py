"""The full-band smoother (the methods ``model``, ``calibrated`` and ``smoother``).

A Kalman/Rauch-Tung-Striebel smoother over the closed loop (:mod:`.estimator`): the loop's
model driven by the rails (:mod:`.model`; a digital controller's sampled-data loop,
:mod:`.sampled`), the steady-state gains (:mod:`.kalman`), the joints found in the innovations
(:mod:`.joints`) and their heights fitted again on the corners' kinematics (:mod:`.heights`), and
the profile's error from the smoother's own error model (:mod:`.error_model`). Its settings are one
:class:`SmootherOptions`. A long record is estimated in chunks (:mod:`.chunked`); several records of one
vehicle on its set-up made once (:mod:`.batch`, :func:`estimate_records`).
"""

from .estimator import CALIBRATE, CALIBRATION_SPAN, LABELS, NOISE_FLOOR, estimate_smoother, linear_stretch, noise_levels
from .options import SmootherOptions
from .batch import VehicleSetup, estimate_records, estimate_with_setup, setup_from_estimate

__all__ = ["estimate_smoother", "SmootherOptions", "CALIBRATE", "CALIBRATION_SPAN", "LABELS", "NOISE_FLOOR",
           "linear_stretch", "noise_levels", "estimate_records", "estimate_with_setup", "setup_from_estimate", "VehicleSetup"]
