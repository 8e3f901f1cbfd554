"""Commands of guideway monitoring: ``estimate`` (steps and profiles from a record) and ``score``."""

from __future__ import annotations

import math
from pathlib import Path

from .common import CliError, check_out_folder, load_params, positive, quantity, speed

__all__ = ["cmd_estimate", "cmd_score", "score_conditions", "method_timeout", "chunk_length", "CHUNK_DEFAULT",
           "record_files", "folder_names", "RECORD_SUFFIXES"]


def method_timeout(text: str | None) -> float:
    """``--method-timeout`` in seconds (default :data:`maglevsim.monitoring.plugins.DEFAULT_TIMEOUT`).

    Parameters
    ----------
    text : str or None
        A duration with its unit (``"30 s"``).

    Returns
    -------
    float, [s]
    """
    from ..monitoring.plugins import DEFAULT_TIMEOUT

    if text is None:
        return DEFAULT_TIMEOUT
    value = quantity("--method-timeout", "time")(text)
    if not value > 0:
        raise CliError(f"--method-timeout: expected a duration > 0, got {text!r}")
    return value


def _told_logger(args):
    """The acquisition chain told: ``--logger``, else ``run.json``'s ``acquisition`` beside the record, else
    ``"auto"`` (identified)."""
    import json

    from ..acquisition import parse_chain
    from ..errors import InputError

    text = getattr(args, "logger", None)
    if text is not None:
        try:
            return "auto" if text.strip().lower() == "auto" else parse_chain(text, name="--logger")
        except InputError as exc:
            raise CliError(str(exc)) from None
    meta = Path(args.measured).parent / "run.json"
    if meta.is_file():
        try:
            told = json.loads(meta.read_text(encoding="utf-8")).get("acquisition")
        except (OSError, ValueError, AttributeError):
            return "auto"
        if isinstance(told, str):
            try:
                return parse_chain(told, name=f"{meta}: acquisition")
            except InputError as exc:
                raise CliError(str(exc)) from None
    return "auto"


def cmd_estimate(args) -> int:
    """``maglevsim estimate``: joint steps and rail profiles from an onboard record.

    Parameters
    ----------
    args : argparse.Namespace
        ``measured``, ``out``, ``params``, ``speed`` and ``start`` (text with units, or None),
        ``method`` (a name or ``module:function``), ``method_command``, ``method_timeout``, ``map``,
        ``calibrate`` (``"on"``/``"off"``: method model only), ``controller_rate`` (text with unit, or None)
        ``joint_heights`` (``"kinematic"``/``"loop"``: method model only) and ``speed_tolerance``
        (the tachometer's scale error, a fraction: methods model, smoother, calibrated).
    """
    from ..monitoring.plugins import resolve_method
    from ..records import load_record
    from ..plots import estimate_figure, save_figure

    method = resolve_method(args.method, command=args.method_command, timeout=method_timeout(args.method_timeout))
    params = load_params(args.params)
    check_out_folder("--out", args.out)
    files = record_files(args.measured, getattr(args, "more", None) or (), getattr(args, "calibration", None))
    if files is not None:
        return _estimate_batch(args, method, params, files, getattr(args, "controller_rate", None),
                               getattr(args, "calibrate", None))
    v = speed("--speed", args.speed) if args.speed is not None else None
    x0 = quantity("--start", "length")(args.start) if args.start is not None else 0.0
    calibrate = getattr(args, "calibrate", None)
    rate = getattr(args, "controller_rate", None)
    smoother = args.method in (None, "model", "smoother", "calibrated") and args.method_command is None
    chunk = chunk_length(getattr(args, "chunk", None)) if smoother else None
    if getattr(args, "chunk", None) is not None and not smoother:
        raise CliError(f"--chunk: only for --method model, smoother or calibrated, not "
                       f"{args.method or args.method_command!r}")
    if smoother:
        from ..errors import RecordError
        from ..monitoring.smoother.chunked import chunk_memory
        from ..ranges import check_memory
        from ..records.reader import open_record

        try:
            reader = open_record(args.measured, args.map, speed=v, start=x0)
        except RecordError:                 # the whole record's loader says what is wrong, as for any record
            reader = None
        if reader is not None and chunk is not None and reader.n * reader.dt > 1.5 * chunk:
            return _estimate_chunked(args, method, params, reader, chunk, rate, calibrate)
        if reader is not None:              # the whole record at once: its memory checked before it is read
            reader.close()
            check_memory(chunk_memory(reader.n, len(reader.names)), key="--chunk", error=CliError,
                         advice="give --chunk (a length of record, '5 min') to estimate the record in pieces")
        record = reader.record if reader is not None and not reader.streamed else None
        del reader
    else:
        record = None
    if record is None:
        record = load_record(args.measured, args.map, speed=v, start=x0)
    if args.method in (None, "model") and args.method_command is None:
        import dataclasses

        from ..monitoring import estimate_smoother

        estimate = estimate_smoother(record, params, options=_smoother_options(args, rate), calibrate=calibrate)
        estimate = dataclasses.replace(estimate, method=method.label)
    else:
        if getattr(args, "joint_heights", None) is not None:
            raise CliError(f"--joint-heights: only for --method model, not {args.method or args.method_command!r}")
        tol = getattr(args, "speed_tolerance", None)
        if getattr(args, "logger", None) is not None:
            raise CliError(f"--logger: only for --method model, not {args.method or args.method_command!r}")
        for option, value in (("--controller-rate", rate), ("--speed-tolerance", tol)):
            if value is not None and args.method not in ("smoother", "calibrated"):
                raise CliError(f"{option}: only for --method model, smoother or calibrated, not "
                               f"{args.method or args.method_command!r}")
        if calibrate is not None:
            raise CliError(f"--calibrate: only for --method model (the smoother on the calibrated vehicle), not "
                           f"{args.method or args.method_command!r}")
        if rate is not None or tol is not None:
            told = {"controller_rate_hz": positive("--controller-rate", "frequency", rate) if rate is not None else None,
                    "speed_tolerance": positive("--speed-tolerance", "dimensionless", tol, zero=True)
                    if tol is not None else None}
            estimate = method(record, params, told)
        else:
            estimate = method(record, params)
    if record.timebase is not None and "time_stamps" not in estimate.info:
        import dataclasses

        estimate = dataclasses.replace(estimate, info={**estimate.info, "time_stamps": record.timebase.to_dict()})
    from ..io import output_folder

    out = Path(args.out)
    with output_folder(out, "estimate", label="--out"):
        estimate.write(out)
        save_figure(estimate_figure(record, estimate), out / "estimate.png")
    _summary(method, estimate, out)
    return 0


def _summary(method, estimate, out: Path) -> None:
    """The lines ``estimate`` prints: the steps, the band, the profile's error, the calibration, notes."""
    import numpy as np

    lo, hi = estimate.band
    print(f"{method.label}: {len(estimate.joints)} steps ({len(estimate.joints_on('left'))} left, "
          f"{len(estimate.joints_on('right'))} right) from {', '.join(estimate.channels)}")
    print(f"profile: wavelengths {lo:.3g} m to {hi:.3g} m" + (" plus the steps" if method.label in ("model", "template")
                                                              else ""))
    if estimate.profile_std is not None and np.isfinite(estimate.profile_std).any():
        # one figure per rail where it is the same along the record; at a changing speed the median
        # and the range (a slow stretch's error is larger)
        cells = []
        for r, rail in enumerate(("left", "right")):
            s_r = estimate.profile_std[:, r][np.isfinite(estimate.profile_std[:, r])] * 1e6
            lo_s, mid, hi_s = (float(np.min(s_r)), float(np.median(s_r)), float(np.max(s_r))) if s_r.size else (
                math.nan,) * 3
            cells.append(f"{rail} {mid:.3g} um" + (f" (median; {lo_s:.3g} to {hi_s:.3g} along the record)"
                                                    if hi_s > 1.01 * lo_s else ""))
        print("profile error (1 sd, in that band): " + ", ".join(cells))
    for name, c in (estimate.info.get("calibration") or {}).items():
        print(f"calibrated {name}: {c['estimate']:.6g} +- {c['std']:.2g} {c['unit']}")
    for note in estimate.notes:
        print(f"note: {note}")
    print(f"wrote {out / 'joints.csv'}, {out / 'profile.csv'}, {out / 'estimate.json'}, {out / 'estimate.png'}")


#: ``--chunk``'s default: a record longer than 1.5 times this is estimated in chunks of it.
CHUNK_DEFAULT = "5 min"


def chunk_length(text: str | None) -> float | None:
    """``--chunk`` in seconds, or None for ``off`` (the whole record at once); default :data:`CHUNK_DEFAULT`.

    Parameters
    ----------
    text : str or None
        A duration with its unit (``"5 min"``), or ``"off"``.

    Returns
    -------
    float or None, [s]
    """
    if text is not None and text.strip().lower() in ("off", "none"):
        return None
    return positive("--chunk", "time", CHUNK_DEFAULT if text is None else text)


def _smoother_options(args, rate):
    """The smoother's options from the command line (methods model, smoother, calibrated)."""
    from ..monitoring import SmootherOptions

    rate = positive("--controller-rate", "frequency", rate) if rate is not None else None
    options = {"controller_rate": rate}
    if getattr(args, "joint_heights", None) is not None:
        options["joint_heights"] = args.joint_heights
    if getattr(args, "speed_tolerance", None) is not None:
        options["speed_tolerance"] = positive("--speed-tolerance", "dimensionless", args.speed_tolerance, zero=True)
    options["logger"] = _told_logger(args)
    return SmootherOptions(**options)


class _Overview:
    """Every k-th sample of a long record's cores, the gaps and the positions: the figure's record."""

    def __init__(self, n: int, points: int = 200_000):
        self.stride = max(1, -(-n // points))
        self.t, self.g, self.x = [], {}, []

    def add(self, record, w0: int, c0: int, c1: int) -> None:
        """Keep the samples ``k * stride`` of the core ``c0 .. c1 - 1`` of a window starting at sample ``w0``."""
        import numpy as np

        idx = np.arange(-(-c0 // self.stride) * self.stride, c1, self.stride) - w0
        idx = idx[(idx >= 0) & (idx < record.t.size)]
        if not idx.size:
            return
        self.t.append(record.t[idx])
        self.x.append(record.x_front()[idx])
        for name, v in record.channels.items():
            if name.startswith("g"):
                self.g.setdefault(name, []).append(v[idx])

    def record(self, source: str):
        import numpy as np

        from ..records import Record

        t = np.concatenate(self.t)
        x = np.concatenate(self.x)
        speed = np.gradient(x, t) if t.size > 1 else None
        speed = np.where(speed > 0, speed, np.median(speed)) if speed is not None else None
        return Record(t, {c: np.concatenate(v) for c, v in self.g.items()}, speed, float(x[0]), source)


def _estimate_chunked(args, method, params, reader, chunk, rate, calibrate) -> int:
    """``estimate`` of a long record in chunks (:func:`maglevsim.monitoring.smoother.chunked.estimate_chunked`):
    ``profile.csv`` written as the cores are done, a progress bar, the figure from every k-th sample."""
    import dataclasses

    from ..io import atomic_write, output_folder
    from ..monitoring import SmootherOptions
    from ..monitoring.plugins import SMOOTHER_METHODS
    from ..monitoring.smoother.chunked import estimate_chunked
    from ..plots import estimate_figure, save_figure
    from .common import progress_bar

    if args.method in ("smoother", "calibrated"):           # the options these methods take, as for a whole record
        for option, value in (("--joint-heights", getattr(args, "joint_heights", None)),
                              ("--logger", getattr(args, "logger", None)),
                              ("--calibrate", calibrate)):
            if value is not None:
                raise CliError(f"{option}: only for --method model, not {args.method!r}")
        calibrate = SMOOTHER_METHODS[args.method]
        tol = getattr(args, "speed_tolerance", None)
        options = SmootherOptions(
            controller_rate=positive("--controller-rate", "frequency", rate) if rate is not None else None,
            speed_tolerance=positive("--speed-tolerance", "dimensionless", tol, zero=True) if tol is not None else None)
    else:
        options = _smoother_options(args, rate)
    out = Path(args.out)
    overview = _Overview(reader.n)
    result = {}
    try:
        with output_folder(out, "estimate", label="--out"):
            with progress_bar("estimating", leave=True) as bar:
                def write(tmp):
                    with open(tmp, "w", encoding="utf-8", newline="\n") as fh:
                        result["estimate"] = estimate_chunked(
                            reader, params, options=options, calibrate=calibrate, chunk=chunk, progress=bar,
                            profile_file=fh, on_chunk=overview.add,
                            name="--chunk")
                atomic_write(out / "profile.csv", write)
            estimate = dataclasses.replace(result["estimate"], method=method.label)
            if reader.timebase is not None and "time_stamps" not in estimate.info:
                estimate = dataclasses.replace(estimate, info={**estimate.info,
                                                               "time_stamps": reader.timebase.to_dict()})
            estimate.write(out, profile=False)
            save_figure(estimate_figure(overview.record(reader.source), estimate), out / "estimate.png")
    finally:
        reader.close()
    _summary(method, estimate, out)
    return 0


#: The files of a folder of records ``estimate`` reads (``maglevsim estimate FOLDER --out DIR``).
RECORD_SUFFIXES = (".csv", ".h5", ".hdf5", ".mat")


def record_files(measured: str, more=(), calibration: str | None = None) -> list[Path] | None:
    """The records ``estimate`` estimates together, or None for one record estimated alone.

    Parameters
    ----------
    measured : str
        ``MEASURED``: a record, or a folder of records (its files of :data:`RECORD_SUFFIXES`, by name).
    more : sequence of str
        ``MORE``: the records after it.
    calibration : str or None
        ``--calibration``: with it, one record is estimated on the set-up it names too.

    Returns
    -------
    list of Path or None
        None: ``MEASURED`` alone, no ``--calibration`` (the single record's path).
    """
    first = Path(measured)
    if first.is_dir():
        found = sorted(p for p in first.iterdir() if p.is_file() and p.suffix.lower() in RECORD_SUFFIXES
                       and not p.name.startswith("."))
        if not found:
            raise CliError(f"MEASURED: {measured} is a folder with no record files ({', '.join(RECORD_SUFFIXES)})")
        if more:
            raise CliError(f"MORE: {more[0]}: give either a folder of records or record files, not both")
        return found
    if not more and calibration is None:
        return None
    return [first, *(Path(m) for m in more)]


def folder_names(files: list[Path]) -> list[str]:
    """Each record's estimate folder under ``--out``: its file's name without the suffix, or with its
    folder's name in front where two records share a name (``run1_measured``), or numbered.

    Parameters
    ----------
    files : list of Path

    Returns
    -------
    list of str
        Distinct names, in the order of ``files``.
    """
    for name in (lambda p: p.stem, lambda p: f"{p.parent.name}_{p.stem}" if p.parent.name else p.stem):
        names = [name(p) for p in files]
        if len(set(names)) == len(names) and all(n and not n.startswith(".") for n in names):
            return names
    return [f"{k:03d}_{p.stem}" for k, p in enumerate(files)]


def _batch_options(args, rate, calibrate):
    """The smoother's options and ``calibrate`` of a batch, as the method asks (model, smoother, calibrated)."""
    from ..monitoring import SmootherOptions
    from ..monitoring.plugins import SMOOTHER_METHODS

    if args.method in ("smoother", "calibrated"):
        for option, value in (("--joint-heights", getattr(args, "joint_heights", None)),
                              ("--logger", getattr(args, "logger", None)), ("--calibrate", calibrate),
                              ("--calibration", getattr(args, "calibration", None))):
            if value is not None:
                raise CliError(f"{option}: only for --method model, not {args.method!r}")
        tol = getattr(args, "speed_tolerance", None)
        return SmootherOptions(
            controller_rate=positive("--controller-rate", "frequency", rate) if rate is not None else None,
            speed_tolerance=positive("--speed-tolerance", "dimensionless", tol, zero=True) if tol is not None
            else None), SMOOTHER_METHODS[args.method]
    return _smoother_options(args, rate), calibrate


def _read_setup(path: str, params, options):
    """The set-up ``--calibration`` names (:func:`maglevsim.monitoring.smoother.batch.setup_from_estimate`)."""
    import json

    from ..errors import InputError
    from ..monitoring.smoother.batch import setup_from_estimate

    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except OSError as exc:
        raise CliError(f"--calibration: {path}: cannot read it ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise CliError(f"--calibration: {path}: not JSON ({exc}); expected an estimate.json") from None
    try:
        return setup_from_estimate(data, params, options=options, source=str(path))
    except InputError as exc:
        raise CliError(f"--calibration: {exc}") from None


def _load_checked(path: Path, args, v, x0):
    """One record of a batch, its memory checked before it is read whole (as a single record's)."""
    from ..monitoring.smoother.chunked import chunk_memory
    from ..ranges import check_memory
    from ..records import load_record
    from ..records.reader import open_record
    from ..errors import RecordError

    try:
        reader = open_record(path, args.map, speed=v, start=x0)
    except RecordError:                      # the whole record's loader says what is wrong
        reader = None
    if reader is not None:
        reader.close()
        check_memory(chunk_memory(reader.n, len(reader.names)), key=str(path), error=RecordError,
                     advice="estimate it alone with --chunk (a length of record, '5 min')")
        if not reader.streamed:
            return reader.record
    return load_record(path, args.map, speed=v, start=x0)


def _estimate_batch(args, method, params, files: list[Path], rate, calibrate) -> int:
    """``estimate`` of several records of one vehicle (or one on a ``--calibration``'s set-up):
    :func:`maglevsim.monitoring.smoother.batch.estimate_with_setup` per record, one estimate folder
    per record under ``--out`` (``--out`` itself for one record file), written as one output folder
    with ``batch.json``. A record that cannot be estimated is one line on stderr; the others are
    written, and the code is 2."""
    import dataclasses
    import json
    import sys

    from ..errors import MaglevError
    from ..io import atomic_write_text, output_folder
    from ..monitoring.smoother.batch import estimate_with_setup
    from ..plots import estimate_figure, save_figure

    label = args.method or args.method_command
    if args.method_command is not None or args.method not in (None, "model", "smoother", "calibrated"):
        raise CliError(f"MORE: several records (or --calibration) only for --method model, smoother or calibrated, "
                       f"not {label!r}")
    if getattr(args, "chunk", None) is not None:
        raise CliError("--chunk: only for one record; the records of a batch are each estimated whole")
    if args.start is not None and len(files) > 1:
        raise CliError("--start: only for one record; each record of a batch starts at its own position (0 m)")
    if getattr(args, "calibration", None) is not None and calibrate is not None:
        raise CliError("--calibrate: not with --calibration (the calibration is the estimate file's)")
    options, calibrate = _batch_options(args, rate, calibrate)
    setup = _read_setup(args.calibration, params, options) if getattr(args, "calibration", None) else None
    v = speed("--speed", args.speed) if args.speed is not None else None
    x0 = quantity("--start", "length")(args.start) if args.start is not None else 0.0
    alone = len(files) == 1 and not Path(args.measured).is_dir()
    names = [None] if alone else folder_names(files)
    out = Path(args.out)
    rows, failed = [], []
    with output_folder(out, "estimate", label="--out") as tmp:
        for k, (path, name) in enumerate(zip(files, names)):
            try:
                record = _load_checked(path, args, v, x0)
                estimate, setup = estimate_with_setup(record, setup, params, options=options, calibrate=calibrate,
                                                      index=k)
            except MaglevError as exc:
                text = str(exc).replace("\n", " ")
                text = text if str(path) in text else f"{path}: {text}"
                if alone:
                    raise CliError(text) from None
                sys.stderr.write(f"maglevsim estimate: error: {text}\n")
                failed.append(str(path))
                rows.append({"record": str(path), "folder": None, "error": text})
                continue
            estimate = dataclasses.replace(estimate, method=method.label)
            if record.timebase is not None and "time_stamps" not in estimate.info:
                estimate = dataclasses.replace(estimate, info={**estimate.info,
                                                               "time_stamps": record.timebase.to_dict()})
            where = out if alone else out / name
            estimate.write(where if alone else tmp / name)
            save_figure(estimate_figure(record, estimate), (where if alone else tmp / name) / "estimate.png")
            del record
            rows.append({"record": str(path), "folder": name, "joints": len(estimate.joints), "error": None})
            if alone:
                _summary(method, estimate, out)
            else:
                lo, hi = estimate.band
                print(f"{path}: {len(estimate.joints)} steps, wavelengths {lo:.3g} m to {hi:.3g} m -> {where}")
                if len(rows) - len(failed) == 1:            # the set-up, once
                    for cname, c in (estimate.info.get("calibration") or {}).items():
                        print(f"calibrated {cname}: {c['estimate']:.6g} +- {c['std']:.2g} {c['unit']}")
                    for note in estimate.notes:
                        print(f"note: {note}")
        if len(failed) == len(files):
            raise CliError(f"no record could be estimated: {rows[0]['error']}")
        if not alone:
            atomic_write_text(tmp / "batch.json", json.dumps(
                {"records": rows, "setup": setup.to_dict() if setup is not None else None}, indent=2) + "\n")
    if not alone:
        done = len(files) - len(failed)
        print(f"estimated {done} of {len(files)} records on one set-up (calibration from "
              f"{setup.calibration_from or 'none'}, acquisition chain from {setup.chain_from or 'none'}); "
              f"wrote {out / 'batch.json'} and a folder per record")
    return 2 if failed else 0


def score_conditions(scenario: str | None, model: str | None, params: str | None) -> dict:
    """What ``score`` states it scored against what: the truth model, the vehicle told, the mismatch.

    Parameters
    ----------
    scenario : str or None
        ``--scenario``: the scenario file the truth was run from (its ``[model]`` and its vehicle,
        :func:`maglevsim.scenario.true_vehicle`).
    model : str or None
        ``--fidelity``: the model ``run --fidelity`` simulated with instead of the scenario's.
    params : str or None
        ``--params``: the parameter file the estimator was given; None: Table 1.

    Returns
    -------
    dict
        ``truth_model``, ``vehicle``, ``mismatch`` and ``mismatch_keys``, as
        :func:`maglevsim.monitoring.score.score_dir` takes them; without ``scenario`` the truth's
        vehicle is not known (``mismatch = "not stated"``), nor its model unless ``model`` says.
    """
    from ..monitoring.score import mismatch
    from ..scenario import true_vehicle
    from ..scenario import Scenario

    told = load_params(params)
    vehicle = "Table 1" if params is None else str(params)
    if scenario is None:
        return {"truth_model": model or "not stated", "vehicle": vehicle, "mismatch": "not stated",
                "mismatch_keys": ""}
    if Path(scenario).is_dir():
        raise CliError(f"--scenario: {scenario} is a folder; expected the scenario file the truth was run from")
    sc = Scenario.from_toml(scenario)
    worst, keys = mismatch(true_vehicle(sc, model), told, sc.sensor_offset)
    return {"truth_model": model or sc.model, "vehicle": vehicle, "mismatch": worst, "mismatch_keys": keys}


def cmd_score(args) -> int:
    """``maglevsim score``: an estimate against a scenario's ground truth.

    Parameters
    ----------
    args : argparse.Namespace
        ``dir`` (written by estimate), ``truth`` (folder), ``tolerance`` (a length with unit, or
        None), ``scenario`` (the truth's scenario file, or None), ``model`` (the model ``run
        --model`` used, or None), ``params`` (the estimator's parameter file, or None).
    """
    from ..monitoring.score import score_dir

    tol = positive("--tolerance", "length", args.tolerance) if args.tolerance is not None else 0.1
    conditions = score_conditions(getattr(args, "scenario", None), getattr(args, "model", None),
                                  getattr(args, "params", None))
    scenario = getattr(args, "scenario", None)
    from ..scenario import Scenario

    l_v = Scenario.from_toml(scenario).params.l_v if scenario else load_params(getattr(args, "params", None)).l_v
    score = score_dir(args.dir, args.truth, tol, **conditions, l_v=l_v)
    from ..monitoring.score_report import write_score_report

    report = write_score_report(score, args.dir, args.truth, l_v=l_v)          # score.json and score.html
    d = score.to_dict()
    fmt = lambda v, s=1.0, u="": "n/a" if v is None else f"{v * s:.4g}{u}"  # noqa: E731
    mm = score.mismatch
    if isinstance(mm, str):
        said = f"{mm} (give --scenario, the file the truth was run from)"
    elif mm == 0 and not score.mismatch_keys:
        said = "none"
    else:
        said = f"{100 * mm:.3g} % at most ({score.mismatch_keys})"
    crime = score.truth_model == "linear" and said == "none"
    print(f"truth model: {score.truth_model}; estimator told: {score.vehicle}; vehicle mismatch: {said}"
          + (" - the inverse crime: the truth is the model-based estimator's own model" if crime else ""))
    print(f"joints: {d['n_true']} true, {d['n_detected']} detected, {d['n_matched']} matched within {tol:g} m")
    print(f"recall {fmt(d['recall'], 100, ' %')}, precision {fmt(d['precision'], 100, ' %')}")
    print(f"height error: RMS {fmt(d['height_rmse'], 1e6, ' um')}, max {fmt(d['height_max_error'], 1e6, ' um')}")
    print(f"position error: RMS {fmt(d['position_rmse'], 1e3, ' mm')}, max {fmt(d['position_max_error'], 1e3, ' mm')}")
    print(f"profile error over the claimed band: RMS {fmt(d['profile_rmse'], 1e6, ' um')}")
    for rail in ("left", "right"):
        cells = [f"{b.band} {fmt(d_b['rmse'], 1e6, ' um')} ({fmt(d_b['relative'], 100, ' %')} of the rail's)"
                 for b, d_b in zip(score.bands, d["bands"]) if b.rail == rail]
        if cells:
            print(f"profile error by waveband, {rail} rail: " + ", ".join(cells))
    print(f"wrote {Path(args.dir) / 'score.json'}, {report}")
    return 0
