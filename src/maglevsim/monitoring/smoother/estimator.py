"""The full-band model-based estimator: a Kalman/Rauch-Tung-Striebel smoother over the closed loop.

1. **Model** (:mod:`.model`): the closed loop of the vehicle it is told (magnets
   linearized at the operating point, amplifier, sensor, PD; for a digital controller, the
   profile's model is the sampled-data loop at the controller's instants, :mod:`.sampled`,
   and the joints' the hold's half period added to the delay) driven by the four corners' rail profiles (a stochastic process
   with the German spectrum's shape), a body disturbance (what the force model does not explain)
   and the accelerometers' bias; the record's gaps, currents and accelerations with white noise
   (its level estimated from the record's second differences, or told). The speed is the
   record's median: the model is time-invariant, its gains solved once (:mod:`.kalman`). The
   record's speed is first rescaled by the front-to-rear lag, weighed against the tachometer's
   tolerance (per window of ``speed_window`` on a long record,
   :func:`~.error_model.piecewise_speed_scale`), and each joint's ``x_std`` is the position
   error that scale leaves.
2. **Joints** (:mod:`.joints`): steps found in the predictor's innovations, their
   heights fitted as constant states by generalized least squares; then each height fitted again
   on its rail's corners from the kinematics alone, the gap plus the acceleration integrated twice
   (:mod:`.heights`: on a real vehicle the loop's response is not the model's, the rail
   under a corner is); their response removed from the record.
3. **Profile**: the smoother's estimate of each corner's rail on what is left, the two corners of
   a rail (the rear one sees what the front one saw ``l_v / v`` earlier) averaged in the track
   coordinate, plus the joints' steps. The front and rear corners are estimated as independent
   inputs (no delay line in the state): cheaper by a factor ``(l_v / (v dt))^2`` in the state
   size, and at the wavelengths of D1 and D2 (``>> l_v``) the two looks are averaged afterwards.
4. **Error bars**: ``left_std``, ``right_std`` are the standard deviation of the profile's error
   within the claimed band, from the smoother's own error model: the Wiener smoother's error
   spectrum of the model (the steady-state smoother's, in the middle of a record), of the front
   and rear corners' errors, combined as the fused profile is, and weighted by the band's filter
   (:func:`maglevsim.monitoring.bands.band_gain`). It is the same at every point (steady state);
   the record's first and last ``trim`` seconds, where the smoother's transient is, are left out
   of the profile.
5. **Band**: from the shortest wave the record resolves (``2.5 v dt``, the anti-aliased logger's
   pass band) to the longest at which the profile's error stays within ``tolerance`` (the error
   model above, integrated from the short end).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import time
from fractions import Fraction
from typing import Mapping

import numpy as np

from ..._threads import one_blas_thread
from ...errors import InputError, MaglevError, RecordError
from ...geometry import RAIL_CORNERS
from ...inputs import cosine_steps
from ...parameters import Parameters
from ...records import CHANNELS, Record
from ..results import Estimate, StepEstimate, onboard, robust_std
from .kalman import innovation_chi2, predict, smooth_rows, steady_gains
from .heights import Whitened, kinematic_heights
from .joints import fit_joints, innovation_templates, joints_in_record
from .error_model import band_std, band_std_longest, error_spectrum, lag_speed_scale_std, piecewise_speed_scale
from .model import smoother_model
from .options import SmootherOptions
from .sampled import resampled, sampled_smoother_model
from .chain_fit import identify_chain
from .varying import varying_speed
from ...acquisition import LinearPhase, SampleHold, chain_from_mapping

#: The log-likelihood by which another chain must fit the joints' transients better than the chain told
#: for the estimate to warn (:mod:`.chain_fit`).
MISMATCH = 25.0

#: The least white noise the model assumes per channel kind (its own precision: a noise-free record
#: is read as one with this noise; below it the Riccati equation loses its accuracy).
NOISE_FLOOR = {"g": 1e-7, "i": 1e-3, "a": 1e-3}

__all__ = ["NOISE_FLOOR", "CALIBRATE", "CALIBRATION_SPAN", "LABELS", "SmootherOptions", "linear_stretch",
           "estimate_smoother", "noise_levels"]


def noise_levels(Y: np.ndarray) -> np.ndarray:
    """White-noise RMS of each channel from its second differences (robust to steps).

    Parameters
    ----------
    Y : ndarray, shape (N, n_y)

    Returns
    -------
    ndarray, shape (n_y,)
        ``robust_std(diff2) / sqrt(6)``, floored at 1e-6 of each channel's range.
    """
    s = np.array([robust_std(np.diff(Y[:, j], 2)) / math.sqrt(6.0) for j in range(Y.shape[1])])
    span = np.ptp(Y, axis=0) if Y.shape[0] else np.ones(Y.shape[1])
    return np.maximum(s, np.maximum(1e-15, 1e-6 * span))


def linear_stretch(record: Record, c_0: float, *, excursion: float = 0.5, margin: float = 0.05) -> tuple[Record, str | None]:
    """The record up to where its vehicle leaves the linear model's range, and a note if it does.

    A gap more than ``excursion * c_0`` from its median (the vehicle close to a contact, or past
    it: a simulated run that stops there, a real one that touched the rail) is beyond any
    linearization; from ``margin`` seconds before the first such sample on, the record is left out.

    Parameters
    ----------
    record : Record
    c_0 : float, [m]
        Nominal clearance.
    excursion : float
        The largest deviation of a gap from its median, as a fraction of ``c_0``.
    margin : float, [s]

    Returns
    -------
    record : Record
        The whole record, or its first part.
    note : str or None
    """
    gaps = [c for c in record.channels if c[0] == "g"]
    if not gaps:
        return record, None
    far = np.zeros(record.t.size, dtype=bool)
    for c in gaps:                                 # a channel at a time: no array of them all
        g = record.channels[c]
        far |= np.abs(g - np.median(g)) > excursion * c_0
    if not far.any():
        return record, None
    first = int(np.argmax(far))
    n = max(0, first - int(round(margin / record.dt)))
    speed = record.speed[:n] if np.ndim(record.speed) else record.speed
    cut = Record(record.t[:n], {c: v[:n] for c, v in record.channels.items()}, speed, record.start, record.source)
    return cut, (f"a gap leaves the linear range at t = {record.t[first]:.4g} s (more than {excursion * c_0 * 1e3:.3g} mm "
                 f"from its median: a contact?); the estimate stops {margin:g} s before")


def _common_prior(calibration, corners) -> tuple[tuple[float, float], float] | None:
    """The priors of the gaps' and the accelerometers' common gain factors a calibration holds, and
    the accelerometers' common log gain it applied (``corners``' mean).

    The calibration (:mod:`maglevsim.monitoring.calibration`) holds the gaps' and currents' common factor at its prior,
    ``gain_tolerance / sqrt(n)`` for the mean of their ``n`` log gains; each accelerometer has the
    tolerance as its prior, so their mean over the ``n_a`` corners has ``gain_tolerance /
    sqrt(n_a)``. What the calibration moved the accelerometers' common by comes through the force
    law's scale (a 1 % nuisance) and is given back to the joints' transients, which measure the gaps
    against the accelerometers directly. None without a calibration, its tolerance or a kind's gains.
    """
    if calibration is None:
        return None
    v = calibration.values
    tol = calibration.info.get("gain_tolerance")
    n_gi = sum(1 for c in "gi" for k in (1, 2, 3, 4) if f"gain_{c}{k}" in v)
    a = [math.log(v[f"gain_a{k}"][0]) for k in corners if f"gain_a{k}" in v]
    if not tol or not n_gi or not a or not any(f"gain_g{k}" in v for k in corners):
        return None
    return (tol / math.sqrt(n_gi), tol / math.sqrt(len(a))), float(np.mean(a))


def _proportional(scale_std: float, X: np.ndarray) -> np.ndarray:
    """The position error [m] a constant scale error of ``scale_std`` leaves at distance ``X`` [m]."""
    return scale_std * np.abs(X)


def _channels(record: Record) -> tuple[str, ...]:
    chans = tuple(c for c in CHANNELS if c in record.channels)
    have = {c[0] for c in chans}
    if "g" not in have:
        raise RecordError(f"{record.source}: the model method needs gap channels (g1..g4); the record has "
                          f"{', '.join(chans) or 'none'}")
    return chans


def _estimate(record: Record, p: Parameters, o: SmootherOptions, calibration, apply_calibration: bool,
              label: str, *, fixed_chain=None, state: dict | None = None) -> Estimate:
    """The smoother on the vehicle ``p`` (module docstring); ``calibration`` (or None) applied to
    the record and the vehicle where ``apply_calibration``, else only reported in ``info``.

    ``fixed_chain`` (an acquisition chain, or None): the chain the models take, neither identified
    nor compared with another (a long record's chunks after the first, :mod:`.chunked`). ``state``
    (a dict, or None) is given what the chunks of a long record carry from one to the next:
    ``chain`` (the chain used), ``x_at(t)`` (the front magnets' position at the times ``t`` [s],
    the speed's scale applied), ``x_std_at(t)`` (the position error the scale leaves there, from the
    record's start [m]; NaN where not known), ``cut`` (the record leaves the linear range) and
    ``samples`` (the samples estimated)."""
    started = time.perf_counter()
    onboard(record)
    min_separation = o.min_separation
    info: dict = {}
    if record.timebase is not None:          # the time column read as the grid it was printed from
        info["time_stamps"] = record.timebase.to_dict()
    if calibration is not None:
        if apply_calibration:
            record = calibration.corrected(record)
            p = calibration.params
        info["calibration_applied"] = bool(apply_calibration)
        info["calibration"] = {k: {"estimate": v[0], "std": v[1], "unit": v[2]} for k, v in calibration.values.items()}
        info["undetermined"] = {k: r for k, r in calibration.undetermined}
    if min_separation <= p.l_v:
        raise RecordError(f"min_separation: expected more than l_v = {p.l_v:g} m, got {min_separation:g} m")
    chans = _channels(record)
    record, cut_note = linear_stretch(record, p.c_0)
    record, position_std = _speed_scaled(record, p, o, info)
    if varying_speed(record.speed, record.dt, o.speed_band):
        from .varying import estimate_pieces

        return estimate_pieces(record, p, o, chans, info, position_std, cut_note, calibration, apply_calibration,
                               label, fixed_chain=fixed_chain, state=state, started=started)
    return _estimate_at(record, p, o, chans, info, position_std, cut_note, calibration, apply_calibration, label,
                        fixed_chain=fixed_chain, state=state, started=started)


def _speed_scaled(record: Record, p: Parameters, o: SmootherOptions, info: dict):
    """The record with its speed's scale applied (the front-to-rear lag's, weighed against the
    tachometer's tolerance; per window of ``speed_window`` on a long record), and the position error
    that scale leaves (a function of the tachometer's distance from the record's start [m], or None);
    what was found goes into ``info``."""
    tol = o.speed_tolerance
    distance = float(record.x_front()[-1] - record.start)
    position_std = None                       # X (the tachometer's distance) -> the speed's position error
    if o.speed_from_lag and distance >= 2 * o.speed_window:
        # a long record: the scale per window of track, against the tachometer's tolerance and slip
        sc = piecewise_speed_scale(record, p.l_v, tol, window=o.speed_window, slip=o.speed_slip)
        ok = np.isfinite(sc.measured_std)
        wsum = float(np.sum(1.0 / sc.measured_std[ok] ** 2)) if ok.any() else 0.0
        scale = float(np.sum(sc.measured[ok] / sc.measured_std[ok] ** 2) / wsum) if wsum else 1.0
        lengths = np.diff(sc.X) / distance
        used = float(lengths @ sc.used)
        used_std = float(math.sqrt(max(lengths @ sc.covariance @ lengths, 0.0)))
        applied = bool(np.any(sc.used != 1.0))
        if applied:
            record = Record(record.t, dict(record.channels), record.speed * sc.scale(record.t), record.start,
                            record.source)
        position_std = sc.position_std
        info.update(speed_scale=scale, speed_scale_std=1.0 / math.sqrt(wsum) if wsum else None,
                    speed_scale_applied=applied, speed_scale_used=used, speed_scale_used_std=used_std,
                    speed_tolerance=tol, speed_slip=o.speed_slip, speed_window_m=o.speed_window,
                    speed_scale_windows=sc.windows())
    elif o.speed_from_lag:
        # the lag's scale (within 5 %), weighted against the tachometer's by their variances
        scale, scale_std = lag_speed_scale_std(record, p.l_v)
        weight = 1.0 if tol is None else (tol ** 2 / (tol ** 2 + scale_std ** 2) if tol > 0 else 0.0)
        applied = bool(abs(scale - 1.0) < 0.05 and weight > 0 and math.isfinite(scale))
        used = 1.0 + weight * (scale - 1.0) if applied else 1.0
        used_std = math.sqrt(weight) * scale_std if applied else (tol if tol is not None else math.nan)
        if applied:
            record = Record(record.t, dict(record.channels), record.speed * used, record.start, record.source)
        info.update(speed_scale=scale, speed_scale_std=scale_std, speed_scale_applied=applied,
                    speed_scale_used=used, speed_scale_used_std=used_std if math.isfinite(used_std) else None,
                    speed_tolerance=tol)
        if math.isfinite(used_std):
            position_std = functools.partial(_proportional, used_std)
    elif tol is not None:
        position_std = functools.partial(_proportional, tol)
    return record, position_std


def _estimate_at(record: Record, p: Parameters, o: SmootherOptions, chans, info: dict, position_std, cut_note,
                 calibration, apply_calibration: bool, label: str, *, fixed_chain=None, state: dict | None = None,
                 started: float, model_speed: float | None = None, x_origin: float = 0.0,
                 own: tuple[float, float] | None = None, error_bars: bool = True) -> Estimate:
    """Steps 1-5 of the module docstring on a record whose speed's scale is applied; the models at
    ``model_speed`` (default the record's median speed); ``x_origin`` [m]: the tachometer's distance
    from the start of the record the speed's scale was found on to this record's start; ``own``
    (``(t0, t1)`` [s]): ``state["explained_own"]`` is the response of the joints met then.
    ``error_bars`` False (with ``state``): steps 4 and 5 left to the caller, who may not need them
    (:mod:`.varying`): ``state["error_bars"]()`` returns the ``band``, the ``profile_std`` row
    (shape (2,), [m], the same at every point) and the ``info`` entries they make; until then the
    estimate's band is ``(shortest, NaN)``, its ``profile_std`` NaN and ``info`` without them."""
    (controller_rate, noise, threshold, min_height, min_separation, trim, passes, joint_channels, length, oversample,
     anti_aliasing, tolerance, cross_talk, cross_talk_distance, joint_window, joint_heights) = (
        o.controller_rate, o.noise, o.threshold, o.min_height, o.min_separation, o.trim, o.passes, o.joint_channels,
        o.length, o.oversample, o.anti_aliasing, o.tolerance, o.cross_talk, o.cross_talk_distance, o.joint_window,
        o.joint_heights)
    X_record = record.x_front() - record.start + x_origin
    t, dt = record.t, record.dt
    need = 0.4
    if t[-1] - t[0] < need:
        raise RecordError(f"{record.source}: the record is {t[-1] - t[0]:g} s long; the model method needs at least "
                          f"{need:g} s (a joint's window and the smoother's transient at each end)")
    trim = min(trim, 0.2 * (t[-1] - t[0]))
    v = float(model_speed) if model_speed is not None else float(np.median(record.speed))
    if not v > 0:
        raise RecordError(f"{record.source}: the model method needs a positive speed, got a median of {v:g} m/s")
    # the acquisition chain told (options or the record's metadata); a delay left in the record by a
    # linear-phase chain is a shift of the record's start
    told = None if o.logger == "auto" else chain_from_mapping(o.logger)
    if told is None and not anti_aliasing:
        told = SampleHold()
    told_delay = told.delay if told is not None else 0.0
    chain_notes: list[str] = []
    if isinstance(told, LinearPhase) and not told.compensated:
        if told.delay_s is None:
            raise RecordError("logger: a linear-phase chain whose delay is not compensated needs its delay "
                              "('linear-phase 3.2 ms')")
        record = Record(record.t, dict(record.channels), record.speed, record.start - v * told.delay_s,
                        record.source)
        told = LinearPhase()
    Y = np.column_stack([record.channels[c] for c in chans])
    Y -= Y.mean(axis=0)
    if noise is None:
        sig = noise_levels(Y)
    else:
        group = {"g": "gap", "i": "current", "a": "acceleration"}
        sig = np.array([float(noise[group[c[0]]]) for c in chans])
        sig = np.maximum(sig, noise_levels(Y) * 1e-3)
    sig = np.maximum(sig, [NOISE_FLOOR[c[0]] for c in chans])
    extra = 0.5 / controller_rate if controller_rate else 0.0
    tpl_params = p.replace(tau_s=p.tau_s + extra)
    auto_window = joint_window == "auto"
    # the joints are found and fitted on the channels named by joint_channels (default the gaps, whose
    # response to a step is the step itself, whatever the vehicle), and removed from every channel
    jsel = [j for j, c in enumerate(chans) if c[0] in joint_channels] or list(range(len(chans)))
    jchans = tuple(chans[j] for j in jsel)
    model_options = dict(rail_scale=o.rail_scale, sigma_d=o.sigma_d, tau_d=o.tau_d, drift=o.drift)

    def detect(chain):
        """The models with the acquisition chain ``chain``, and the joints found and fitted on them."""
        try:
            if controller_rate:
                # the profile's model: the sampled-data loop at the controller's instants
                ratio = Fraction(controller_rate * dt).limit_denominator(1000)
                if abs(float(ratio) - controller_rate * dt) > 1e-6 * controller_rate * dt:
                    raise RecordError(f"controller_rate: {controller_rate:g} Hz is not a ratio of small integers of "
                                      f"the record's {1 / dt:g} Hz")
                pmodel = sampled_smoother_model(p, chans, v, controller_rate, sig * math.sqrt(float(ratio)),
                                                **model_options)
            else:
                ratio, pmodel = None, smoother_model(p, chans, v, dt, sig, chain=chain, **model_options)
            pgains = steady_gains(pmodel.F, pmodel.H, pmodel.Q, pmodel.R)
            # the joints' model: the continuous loop at the record's rate (a digital controller's hold as
            # half its period of delay: the joints' fit reads the gaps' first milliseconds, which the loop
            # barely moves); the profile's own where that is the same model
            if ratio is None and len(jsel) == len(chans):
                jmodel, jgains = pmodel, pgains
            else:
                jmodel = smoother_model(p, jchans, v, dt, sig[jsel], extra_delay=extra, chain=chain, **model_options)
                jgains = steady_gains(jmodel.F, jmodel.H, jmodel.Q, jmodel.R)
        except (np.linalg.LinAlgError, InputError) as exc:
            raise RecordError(f"{record.source or 'record'}: the smoother's model of this record is not usable "
                              f"({exc}); try --calibrate off, another --params, or --method double-integration") from None
        e, _ = predict(jgains, jmodel.H, Y[:, jsel], [0])
        tpl = innovation_templates(tpl_params, jgains, jmodel.H, jchans, v, dt, oversample=oversample, length=length,
                                   anti_aliasing=anti_aliasing, full_channels=chans,
                                   early=_joint_window(length, v, chain) if auto_window else joint_window,
                                   lag=p.l_v / v, chain=chain)
        # the joints' response in the record is made once, from the heights kept (below)
        found, heights, stds, _ = fit_joints(e, tpl, threshold=threshold, min_separation=sep, passes=passes,
                                             min_height=min_height, record_response=False)
        starts = [t[0] + (n + tpl.pre + ph / oversample) * dt for _, n, ph in found]
        return ratio, pmodel, pgains, tpl, found, heights, stds, starts

    sep = max(1, int(round(min_separation / (v * dt))))
    x_front = record.x_front()

    def rear_lags(starts):
        """Each joint's lag from its front corner to its rear one [s]: the time the rear magnets take to
        reach where the front ones met it, at the record's speed (``l_v / v`` at a constant speed)."""
        tau = np.asarray(starts, dtype=float)
        if not tau.size or x_front[-1] <= x_front[0]:
            return np.full(tau.size, p.l_v / v)
        reach = np.interp(np.interp(tau, t, x_front) + p.l_v, x_front, t)
        return np.where(reach > tau, reach - tau, p.l_v / v)

    def at_speed(starts) -> np.ndarray:
        """The joints the kinematic fits read (their step's shape and the rail's covariance taken at
        ``v``): every joint, or in a piece of a record of changing speed (``model_speed`` given) those
        met within twice ``speed_band`` of ``v``, at least 1 % (the others are the neighbouring pieces')."""
        lags = rear_lags(starts)
        if model_speed is None:
            return np.arange(lags.size)
        return np.flatnonzero(np.abs(p.l_v / lags / v - 1.0) <= max(2.0 * o.speed_band, 0.01))

    chain = fixed_chain or told or LinearPhase()
    ratio, pmodel, pgains, tpl, found, heights, stds, starts = detect(chain)
    # the acquisition chain: told, or identified from the joints' transients (gap plus the acceleration
    # integrated twice, where the record has both at a corner)
    kin_corners = [int(c[1]) for c in chans if c[0] == "a" and f"g{c[1]}" in chans]
    fit = None
    sel = at_speed(starts)
    whitened = Whitened()            # the joints' looks whitened per rail level: the chain's fit and the heights'
    if sel.size and kin_corners and fixed_chain is None:
        fit = identify_chain(t, {k: record.channels[f"g{k}"] for k in kin_corners},
                             {k: record.channels[f"a{k}"] for k in kin_corners},
                             [(found[i][0], starts[i]) for i in sel], v, rear_lags(starts)[sel],
                             noise_gap=float(np.mean([s for c, s in zip(chans, sig) if c[0] == "g"])),
                             noise_acceleration=float(np.mean([s for c, s in zip(chans, sig) if c[0] == "a"])),
                             length=length, window=o.height_window, told=told, whitened=whitened)
    acquisition = {**chain.to_dict(), "corner_std_hz": None, "delay_std_s": None, "told": told is not None,
                   "identified": False}
    if told is not None:
        acquisition["delay_s"] = told_delay
    if fixed_chain is not None:
        acquisition["fixed"] = True
    if fit is not None and told is None:
        acquisition.update({**fit.chain.to_dict(), "corner_std_hz": fit.corner_std, "delay_std_s": fit.delay_std,
                            "identified": True, "loglik_gain": fit.loglik - fit.loglik_linear_phase,
                            "windows": fit.windows, "chi2": fit.chi2})
        if fit.chain != chain:
            chain = fit.chain
            ratio, pmodel, pgains, tpl, found, heights, stds, starts = detect(chain)
    elif fit is not None:
        # the told chain against the one the transients fit best
        gain = fit.loglik - fit.loglik_told
        acquisition.update({"best_fit": fit.chain.describe(), "best_fit_delay_s": fit.chain.delay,
                            "loglik_gain": gain, "windows": fit.windows})
        if gain > MISMATCH:
            chain_notes.append(f"warning: the joints' transients do not fit the acquisition chain told "
                               f"({told.describe()}, delay {told_delay * 1e3:.3g} ms): {fit.chain.describe()} (delay "
                               f"{fit.chain.delay * 1e3:.3g} ms) fits them better by a log-likelihood of {gain:.3g} over "
                               f"{fit.windows} windows; the heights may be off by a scale")
    info["acquisition"] = acquisition
    sel = at_speed(starts)
    if joint_heights == "kinematic" and sel.size:
        corners = [int(c[1]) for c in chans if c[0] == "a" and f"g{c[1]}" in chans]
        if corners:
            gstd = ({k: calibration.values[f"gain_g{k}"][1] for k in corners if f"gain_g{k}" in calibration.values}
                    if calibration is not None and apply_calibration else None)
            prior = _common_prior(calibration, corners) if gstd else None
            factor_options = {"common_std": prior[0], "acceleration_gain": prior[1]} if prior else {}
            kin = kinematic_heights(t, {k: record.channels[f"g{k}"] for k in corners},
                                    {k: record.channels[f"a{k}"] for k in corners},
                                    [(found[i][0], starts[i]) for i in sel], v, rear_lags(starts)[sel],
                                    noise_gap=float(np.mean([s for c, s in zip(chans, sig) if c[0] == "g"])),
                                    noise_acceleration=float(np.mean([s for c, s in zip(chans, sig) if c[0] == "a"])),
                                    window=o.height_window, rail_scale=o.height_rail_scale,
                                    rail_shortest=o.height_rail_shortest, length=length,
                                    anti_aliasing=anti_aliasing, gain_std=gstd, chain=chain, whitened=whitened,
                                    **factor_options)
            kin_h, kin_s = np.full(len(found), np.nan), np.full(len(found), np.nan)
            kin_h[sel], kin_s[sel] = kin.heights, kin.stds
            if model_speed is not None:
                # a piece of a record of changing speed: the templates' lag is the piece's, not the
                # joint's; the front corner's own kinematic fit says when it met the step
                starts = list(starts)
                for i, when in zip(sel, kin.starts):
                    if math.isfinite(when):
                        starts[i] = float(when)
            ok = np.isfinite(kin_h)
            heights, stds = np.where(ok, kin_h, heights), np.where(ok, kin_s, stds)
            info["kinematic_heights"] = {"joints": int(ok.sum()), "of": len(found), "chi2": kin.chi2,
                                         "window_m": o.height_window, "rail_scale": kin.rail_scale,
                                         "rail_shortest_m": kin.rail_shortest,
                                         **{k: (float(x) if math.isfinite(x) else None) for k, x in (
                                             ("gap_factor", kin.gap_factor), ("gap_factor_std", kin.gap_factor_std),
                                             ("gap_correction", kin.gap_correction),
                                             ("gap_correction_std", kin.gap_correction_std))},
                                         "gap_factor_by_corner": {str(k): [float(x) for x in v]
                                                                  for k, v in kin.corner_factors.items()},
                                         "gap_correction_by_corner": {str(k): float(x)
                                                                      for k, x in kin.corner_corrections.items()},
                                         "acceleration_correction": float(kin.acceleration_correction)}
    explained = joints_in_record(found, heights, tpl, Y.shape[0])
    if own is not None and state is not None:
        # the response of the joints this window owns (met within ``own``), for a caller that
        # assembles a record's joints from several windows (:mod:`.varying`)
        mine = [i for i, tau in enumerate(starts) if own[0] <= tau < own[1]]
        state["explained_own"] = (joints_in_record([found[i] for i in mine], np.asarray(heights)[mine], tpl, Y.shape[0])
                                  if mine else np.zeros_like(Y))
    free = np.subtract(Y, explained, out=Y)       # the record less the joints (Y is not read again)
    if ratio is not None:                      # the record at the controller's instants t[0] + k / rate
        free = resampled(free, ratio.numerator, ratio.denominator)
    tp = t[0] + np.arange(free.shape[0]) * pmodel.dt
    keep = int(np.count_nonzero(tp <= t[-1]))            # the instants within the record: the first ones
    free, tp = free[:keep], tp[:keep]
    e2, xr = predict(pgains, pmodel.H, free, pmodel.rail_rows)
    if ratio is not None and chain.continuous() is not None:
        tp = tp - chain.delay          # the sampled-data model has no chain: at its band, the chain's delay

    chi2 = innovation_chi2(e2, np.linalg.inv(pgains.S))
    x_front = record.x_front()
    joints = []
    taus = np.array(starts, dtype=float)
    x_std = (position_std(np.interp(taus, t, X_record)) if position_std is not None and taus.size
             else np.full(taus.size, math.nan))
    for (rail, n, ph), h, s, tau, xs_ in zip(found, heights, stds, starts, x_std):
        joints.append(StepEstimate(rail, float(np.interp(tau, t, x_front)), float(h), float(s), float(tau),
                                   float(xs_)))
    # a step far smaller than one on the other rail nearby is that one's cross-talk through the body
    # (its response mismatched where the vehicle is not the one told), not a joint
    on = {}
    for rail in RAIL_CORNERS:                       # each rail's steps, by position
        mine = sorted((j.x, abs(j.height)) for j in joints if j.rail == rail)
        on[rail] = (np.array([x for x, _ in mine]), np.array([h for _, h in mine]))

    def cross_talk_of_other(j):
        x, h = next(v for rail, v in on.items() if rail != j.rail)
        lo, hi = np.searchsorted(x, [j.x - cross_talk_distance, j.x + cross_talk_distance])
        near = np.abs(x[lo:hi] - j.x) < cross_talk_distance
        return bool(np.any(near & (abs(j.height) < cross_talk * h[lo:hi])))
    joints = [j for j in joints if not cross_talk_of_other(j)]
    joints.sort(key=lambda j: (j.rail, j.x))
    # -- profile --------------------------------------------------------------------------------------
    corners = smooth_rows(pgains, e2, xr, pmodel.rail_rows)
    corners *= pmodel.rail_unit
    dx = v * dt
    inner = (tp >= t[0] + trim) & (tp <= t[-1] - trim)
    xs = np.interp(tp[inner], t, x_front)
    xg = np.arange(xs[0], xs[-1] - p.l_v, dx) if xs[-1] - xs[0] > p.l_v + 4 * dx else np.arange(xs[0], xs[-1], dx)
    prof = np.zeros((xg.size, 2))
    for r, (rail, (front, rear)) in enumerate(RAIL_CORNERS.items()):
        hf = np.interp(xg, xs, corners[inner, front - 1])
        hr = np.interp(xg, xs - p.l_v, corners[inner, rear - 1])
        prof[:, r] = 0.5 * (hf + hr)
        mine = [j for j in joints if j.rail == rail]
        prof[:, r] += cosine_steps(xg, [j.x for j in mine], [j.height for j in mine], length)
    # -- error bars and band ---------------------------------------------------------------------------
    short = 2.5 * float(np.max(record.speed)) * dt
    longest = max(10.0 * short, v * (t[-1] - t[0]))

    def errors():
        """The band, the profile's standard deviation (shape (2,), [m]) and their ``info`` entries."""
        freqs = np.geomspace(v / (4 * longest), 0.5 / pmodel.dt * 0.999, 400)
        dens = error_spectrum(pmodel, pgains, freqs, p.l_v / v)
        # the error of [short, L] grows as L grows: the longest L within tolerance
        lengths = v / freqs[::-1]                                           # increasing wavelengths
        cand = lengths[lengths > 2 * short]
        errs = band_std_longest(freqs, dens, v, short, cand, dx).max(axis=1)
        ok = cand[errs <= tolerance]
        band = (short, float(ok.max()) if ok.size else float(cand[0]))
        std = band_std(freqs, dens, v, band, dx)
        return band, std, {"profile_std_m": {"left": float(std[0]), "right": float(std[1])},
                           "band_std_m": {name: [float(x) for x in band_std(freqs, dens, v, (lo, hi), dx)]
                                          for name, lo, hi in (("short", short, 3.0), ("D1", 3.0, 25.0),
                                                               ("D2", 25.0, 70.0))}}

    if error_bars or state is None:
        band, std, error_info = errors()
    else:
        band, std, error_info = (short, math.nan), np.full(2, math.nan), {}
        state["error_bars"] = errors
    profile_std = np.repeat(std[None, :], xg.size, axis=0)
    info.update({"runtime_s": time.perf_counter() - started, "speed_mps": v,
                 "noise_std": {c: float(s) for c, s in zip(chans, sig)},
                 "innovation_chi2": chi2, **error_info,
                 "controller_rate_hz": controller_rate, "vehicle": {"m": p.m, "K_z": p.K_z, "K_i": p.K_i,
                                                                     "f_amp": p.f_amp, "tau_s": p.tau_s}})
    notes = [] if {"i", "a"} <= {c[0] for c in chans} else \
        ["no current or no acceleration channels: the profile's long waves rest on the other channels and the prior"]
    if cut_note:
        notes.append(cut_note)
    notes += chain_notes
    if state is not None:
        state.update(chain=chain, cut=cut_note is not None, samples=t.size, explained=explained, noise=sig,
                     x_at=lambda tt: np.interp(tt, t, x_front),
                     x_std_at=lambda tt: (position_std(np.interp(np.atleast_1d(tt), t, X_record))
                                          if position_std is not None else np.full(np.size(tt), math.nan)))
    return Estimate(label, tuple(joints), xg, prof, band, tuple(notes), chans, info, profile_std)


#: What ``calibrate`` may be (besides a calibration itself): :func:`estimate_smoother`.
CALIBRATE = ("auto", "on", "report", "off")

#: The registry's name of the smoother for each ``calibrate`` (:data:`maglevsim.monitoring.METHODS`):
#: the label of its estimate.
LABELS = {"auto": "model", "on": "calibrated", "report": "model", "off": "smoother"}

#: The longest stretch of a record the calibration reads by default [s]
#: (:attr:`SmootherOptions.calibration_span`).
CALIBRATION_SPAN = SmootherOptions.calibration_span


# one BLAS thread: the estimator's matrices are small (a Jacobian of some thousand rows by 21, windows of a
# few hundred samples), and BLAS's threads on them lose time, many times over on a busy machine
@one_blas_thread()
def estimate_smoother(record: Record, params: Parameters | None = None, *,
                      options: SmootherOptions | Mapping | None = None, calibrate="auto") -> Estimate:
    """Joints and full-band rail profiles with error bars from an onboard record (module docstring).

    Parameters
    ----------
    record : Record
        Onboard channels (``g`` of some corners, optionally ``i``, ``a``), speed and start position.
    params : Parameters, optional
        The vehicle told (default Table 1), and the calibration's starting point; given the true
        vehicle and ``calibrate="off"``, the estimate is the bound this smoother has on the record.
    options : SmootherOptions or mapping, optional
        The smoother's settings (a mapping is read by :meth:`SmootherOptions.from_mapping`, with
        units); default :class:`SmootherOptions`'s.
    calibrate : {"auto", "on", "report", "off", True, False, None} or a calibration
        ``"auto"`` (the default, the method ``model``; None the same): calibrate the vehicle and the
        sensors' gains from the record's first ``options.calibration_span`` seconds where the
        record allows it (:func:`maglevsim.monitoring.calibration.calibrate`, with the force law
        that explains the record's accelerations better) and estimate on the calibrated vehicle
        and the gain-corrected record (the quantities and gains the record determines; the rest
        as told), or, on a record it cannot calibrate from, on the vehicle told, with a note saying
        why; ``"on"``/True (the method ``calibrated``): the same, but a record it cannot calibrate
        from is refused; ``"report"``: calibrate and report the calibrated vehicle with its
        standard errors (``info``, ``estimate.json``), but estimate on the vehicle told and the
        record as logged; ``"off"``/False (the method ``smoother``): no calibration. A calibration
        object (``params``, ``corrected(record)``, ``values``, ``undetermined``, as
        :class:`maglevsim.monitoring.Calibration`) is applied as it is. The sensors' gains are what
        a joint's height error is made of on a real vehicle; the calibration takes the vehicle told
        as the magnets' design point (``design_mass``).

    Returns
    -------
    Estimate
        Its method the name ``calibrate`` stands for (:data:`LABELS`; ``"model"`` with a calibration object);
        ``profile_std`` with ``left_std``, ``right_std``; ``info`` with the noise, the model's
        settings and the calibration.

    Raises
    ------
    MaglevError
        ``calibrate`` is on and the record cannot calibrate the vehicle (no corner with both a gap
        and a current channel).
    InputError
        ``calibrate`` or an option is none of the above.
    RecordError
        The record is too short, has no gap channels or no positive speed, or the smoother's model
        of it is not usable.
    """
    o, p, calibrate = _settings(options, params, calibrate)
    if not isinstance(calibrate, str):          # a calibration of the vehicle, applied as it is
        return _estimate(record, p, o, calibrate, True, "model")
    span = o.calibration_span
    part = record
    if calibrate != "off" and span is not None and record.t[-1] - record.t[0] > span:
        n = int(np.searchsorted(record.t, record.t[0] + span))
        speed = record.speed[:n] if np.ndim(record.speed) else record.speed
        part = Record(record.t[:n], {c: v[:n] for c, v in record.channels.items()}, speed, record.start,
                      record.source)
    calibration, notes = _calibrated(part, p, o, calibrate)
    est = _estimate(record, p, o, calibration, calibrate in ("auto", "on"), LABELS[calibrate])
    if notes:
        est = dataclasses.replace(est, notes=est.notes + notes)
    return est


def _settings(options, params, calibrate) -> tuple[SmootherOptions, Parameters, object]:
    """The options, the vehicle told and ``calibrate`` (one of :data:`CALIBRATE` or a calibration) read
    as :func:`estimate_smoother` reads them; a bad one raises InputError."""
    if options is None:
        o = SmootherOptions()
    elif isinstance(options, SmootherOptions):
        o = options
    elif isinstance(options, Mapping):
        o = SmootherOptions.from_mapping(options)
    else:
        raise InputError(f"options: expected SmootherOptions or a mapping, got a {type(options).__name__}")
    p = params or Parameters.paper()
    if calibrate is True:
        calibrate = "on"
    elif calibrate is False:
        calibrate = "off"
    elif calibrate is None:
        calibrate = "auto"
    if isinstance(calibrate, str) and calibrate not in CALIBRATE:
        raise InputError(f"calibrate: expected one of {', '.join(CALIBRATE)}, got {calibrate!r}")
    return o, p, calibrate


def _calibrated(part: Record, p: Parameters, o: SmootherOptions, calibrate: str) -> tuple[object, tuple[str, ...]]:
    """The calibration of the vehicle from ``part`` (the record's first ``calibration_span``), or None, and
    its notes, as ``calibrate`` (one of :data:`CALIBRATE`) asks (:func:`estimate_smoother`)."""
    calibration, notes = None, ()
    if calibrate == "off":
        return calibration, notes
    from ..calibration.vehicle import calibrate as run_calibration

    try:
        calibration = _calibration(run_calibration, part, p, o.controller_rate)
        law = calibration.info.get("magnet")
        other = calibration.info.get("other_law_unexplained")
        if other is not None:
            notes = (f"calibrated with the {law} magnet law: it leaves "
                     f"{calibration.info['body_unexplained']:.2g} of the accelerations unexplained, the "
                     f"{'linear' if law == 'nonlinear' else 'nonlinear'} law {other:.2g}",)
    except MaglevError as exc:
        if calibrate == "on":
            raise
        notes = (f"not calibrated ({exc}); the vehicle as told",)
    return calibration, notes


def _joint_window(length: float, speed: float, chain) -> float:
    """The automatic ``joint_window`` [s]: the step's transition ``length / v``, 0.5 ms, and twice the
    acquisition chain's delay (a causal analog low-pass delays the step by its group delay and spreads
    its rise over about twice that; a compensated linear-phase chain adds nothing)."""
    delay = float(chain.delay)
    return length / speed + 5e-4 + (2.0 * delay if math.isfinite(delay) and delay > 0 else 0.0)


def _calibration(run_calibration, record: Record, params: Parameters, rate: float | None):
    """The record's calibration with the force law that explains its accelerations better.

    The design's nonlinear law (a real magnet) and eq. 2's linear law (a record of the linear
    model) are both fitted; the one whose body relation leaves the smaller part of the
    accelerations' power unexplained is kept (``info["other_law_unexplained"]`` the other's).
    Without accelerometers there is no body relation to tell them apart: the nonlinear law
    (``run_calibration``'s ``magnet="best"``, :func:`maglevsim.monitoring.calibration.calibrate`)."""
    return run_calibration(record, params, sample_rate=rate, magnet="best")
