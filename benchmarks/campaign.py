"""Benchmark of maglevsim campaigns: scenarios per minute into the dataset, locally and on Dask.

Run: ``python benchmarks/campaign.py`` (``--scenarios N``, default 1200; ``--quick`` for 200).
``--realistic`` instead runs the example bench campaign (``examples/bench_campaign.toml``: a
sampled-nonlinear truth, vehicles drawn off their design point, the anti-aliased logger with
calibration errors and a tachometer; default 200 scenarios) with ``--workers`` local workers,
next to the linear campaign above (the same base, ``[model]`` removed) on the same machine, then
the example campaign again on a Dask cluster on loopback (``dask scheduler`` and ``--workers``
``dask worker --nthreads 1`` subprocesses under their nannies; ``--no-dask``: not), its rate
against the local one and its dataset checked identical to the local one's.

The campaign: ``run.speed`` uniform 5..30 m/s, one joint height per
scenario ``N(0, 0.5 mm)``, ``noise.gap`` one of 1, 2, 5 um, ``vehicle.K_z`` within 5 % (so every
scenario has its own closed loop: no loop is reused), over a base scenario of 10 s at 2 kHz
(20,001 samples): girder joints every 12 m, German low-disturbance roughness from 1 m to 80 m on
both rails, noise on every channel (white noise, accelerometer bias and drift). Stored per
scenario: the 12 noisy channels, the ground truth (``h1..h4``, ``x_front``, ``speed``) and the
joints, float64, about 3.2 MB.

It runs, side by side in one session,

  (a) the peer: the obvious loop with the public API, ``run_scenario`` of each drawn scenario and
      the same tables written with h5py, in one process (on a subset);
  (b) ``run_campaign(workers=1)``, in this process (on the same subset);
  (c) ``run_campaign(workers=2)``: local worker processes, all N scenarios;
  (d) the same campaign on a Dask cluster on loopback: ``dask scheduler`` and two ``dask worker``
      processes (one thread each, under their nannies: distributed's default) started as
      subprocesses, all N scenarios;
  (e) the same with ``dask worker --no-nanny`` (a nanny starts its worker with
      ``MALLOC_TRIM_THRESHOLD_=65536``, which turns every large temporary array into fresh pages);

and prints the rate (scenarios per minute, wall clock, from opening the dataset to the last
commit), the CPU time per scenario of each stage (workers, and the parent's writing) and of every
process of (c) together, the ratios, the load average of the machine (others share it), how many cores the run's processes
got, and checks that (d)'s and (e)'s datasets are identical to (c)'s and (b)'s scenarios to
(c)'s: every dataset and attribute but ``created``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import h5py
import numpy as np

BASE = """
[run]
duration = "10 s"
sample_rate = "2 kHz"
speed = "20 m/s"

[guideway.joints]
spacing = "12 m"
height = "0.2 mm"
seed = 3

[guideway.random]
spectrum = "german-low"
band = ["1 m", "80 m"]
seed = 1
correlation = 0.5

[noise]
gap = "2 um"
current = "20 mA"
acceleration = "0.02 m/s^2"
acceleration_bias = "0.01 m/s^2"
acceleration_drift = "1e-3 m/s^2/s^0.5"
seed = 5
"""

CAMPAIGN = """
[campaign]
base = "base.toml"
scenarios = {n}
seed = 42

[vary]
"run.speed" = {{ uniform = ["5 m/s", "30 m/s"] }}
"guideway.joints.height" = {{ normal = ["0 mm", "0.5 mm"] }}
"noise.gap" = {{ choice = ["1 um", "2 um", "5 um"] }}
"vehicle.K_z" = {{ relative_normal = 0.05 }}
"""


def machine() -> str:
    cpu = "unknown cpu"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import dask
    import distributed

    return (f"{platform.node()}: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numpy {np.__version__}, h5py {h5py.__version__} (HDF5 {h5py.version.hdf5_version}), "
            f"dask {dask.__version__}, distributed {distributed.__version__}")


def load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


# -- (a) the peer ------------------------------------------------------------------------------------
def naive(campaign, indices, path: Path) -> float:
    """run_scenario of each drawn scenario, and its tables written with h5py: seconds."""
    from maglevsim import run_scenario
    from maglevsim.campaign.worker import draw, job_from_campaign

    job = job_from_campaign(campaign)
    start = time.perf_counter()
    with h5py.File(path, "w") as f:
        for i in indices:
            changes, drawn, _ = draw(job, i)
            run = run_scenario(campaign.base.with_values(changes))
            g = f.create_group(f"scenarios/{i:06d}")
            m = g.create_group("measured")
            m.create_dataset("t", data=run.measured.t)
            for k, name in enumerate(run.measured.outputs):
                m.create_dataset(name, data=np.ascontiguousarray(run.measured.y[:, k]))
            tr = g.create_group("truth")
            for name, col in (("t", run.inputs.t), ("x_front", run.inputs.x_front)):
                tr.create_dataset(name, data=col)
            for k in range(4):
                tr.create_dataset(f"h{k + 1}", data=np.ascontiguousarray(run.inputs.h[:, k]))
            tr.create_dataset("speed", data=np.full(run.inputs.t.shape, run.scenario.motion.speed))
            j = g.create_group("joints")
            j.create_dataset("rail", data=np.array([x.rail for x in run.joints], dtype="S5"))
            for name, attr in (("x", "position"), ("height", "height"), ("length", "length")):
                j.create_dataset(name, data=np.array([getattr(x, attr) for x in run.joints]))
            for key, value in drawn.items():
                g.attrs[key] = value
            f.flush()
    return time.perf_counter() - start


# -- datasets --------------------------------------------------------------------------------------------
def items(path: Path, groups=None) -> dict:
    """Every dataset and attribute but ``created``, by path; object references (of the dimension scales,
    which depend on the order the scenarios were committed in) as the names of what they point to."""
    out = {}
    with h5py.File(path, "r") as f:
        names = {hash(f.id): "/"}
        f.visititems(lambda name, obj: names.__setitem__(hash(obj.id), "/" + name))

        def named(key, value):
            if key == "DIMENSION_LIST":
                return np.array([[names[hash(f[r].id)] for r in refs] for refs in value])
            if key == "REFERENCE_LIST":
                return np.array([(names[hash(f[r].id)], int(d)) for r, d in value])
            return np.asarray(value)

        def visit(name, obj):
            if groups is not None and name.startswith("scenarios/") and name.split("/")[1] not in groups:
                return
            for key, value in obj.attrs.items():
                out[f"{name}@{key}"] = named(key, value)
            if isinstance(obj, h5py.Dataset):
                out[name] = obj[()]
        if groups is None:
            visit("/", f)
        f.visititems(visit)
    out.pop("/@created", None)
    return out


def identical(a: Path, b: Path, groups=None) -> bool:
    ia, ib = items(a, groups), items(b, groups)
    return ia.keys() == ib.keys() and all(np.array_equal(ia[k], ib[k]) for k in ia)


# -- (d) a Dask cluster of subprocesses --------------------------------------------------------------
class DaskCluster:
    """``dask scheduler`` and ``dask worker`` processes on 127.0.0.1."""

    def __init__(self, folder: Path, workers: int = 2, nanny: bool = True):
        dask = shutil.which("dask", path=os.path.dirname(sys.executable)) or "dask"
        info = folder / "scheduler.json"
        self.procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                                        "--scheduler-file", str(info)], stdout=subprocess.DEVNULL,
                                       stderr=subprocess.DEVNULL)]
        deadline = time.monotonic() + 60
        while not info.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        self.address = json.loads(info.read_text())["address"]
        for _ in range(workers):
            self.procs.append(subprocess.Popen([dask, "worker", self.address, "--nthreads", "1", "--nworkers", "1",
                                                "--memory-limit", "0", "--no-dashboard",
                                                "--local-directory", str(folder)] + ([] if nanny else ["--no-nanny"]),
                                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(self.address, timeout="60s") as client:
            client.wait_for_workers(workers, timeout=120)

    def close(self) -> None:
        for p in reversed(self.procs):
            p.terminate()
        for p in self.procs:
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                p.kill()


class CoreMeter:
    """CPU time of this process and every process under it (workers, Dask) over a run, per wall second.

    Call :meth:`sample` as a progress callback: it samples at the first and the last call, while
    the workers are still alive.
    """

    def __init__(self, extra=()):
        import psutil

        self.psutil, self.extra = psutil, list(extra)
        self.first = self.last = None

    def _cpu(self) -> tuple[float, dict]:
        me = self.psutil.Process()
        procs = [me] + me.children(recursive=True) + [self.psutil.Process(p.pid) for p in self.extra]
        procs += [c for p in self.extra for c in self.psutil.Process(p.pid).children(recursive=True)]
        total = {}
        for p in procs:
            try:
                t = p.cpu_times()
                total[p.pid] = t.user + t.system
            except self.psutil.Error:
                pass
        return time.perf_counter(), total

    def sample(self, done, total, failed) -> None:
        if self.first is None:
            self.first = self._cpu()
        if done == total:
            self.last = self._cpu()

    @property
    def cores(self) -> float:
        (t0, a), (t1, b) = self.first, self.last
        return sum(v - a.get(pid, 0.0) for pid, v in b.items()) / (t1 - t0)


def per_scenario(summary) -> dict:
    return {k: v / summary.ran * 1e3 for k, v in (summary.timings or {}).items()}


def realistic(args) -> int:
    """The example bench campaign (sampled-nonlinear truth) against the same campaign with a linear truth."""
    import tomllib

    import tomli_w

    from maglevsim.campaign import load_campaign, run_campaign
    from maglevsim.campaign.store import read_text

    examples = Path(__file__).resolve().parent.parent / "examples"
    folder = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="maglevsim-bench-"))
    folder.mkdir(parents=True, exist_ok=True)
    n = args.scenarios if args.scenarios_given else 200
    text = (examples / "bench_campaign.toml").read_text().replace("scenarios = 200", f"scenarios = {n}")
    base = tomllib.loads((examples / "bench_base.toml").read_text())
    (folder / "bench_base.toml").write_text(tomli_w.dumps(base))
    (folder / "bench_campaign.toml").write_text(text)
    base.pop("model")
    (folder / "linear_base.toml").write_text(tomli_w.dumps(base))
    (folder / "linear_campaign.toml").write_text(text.replace("bench_base.toml", "linear_base.toml"))
    report: dict = {"machine": machine(), "scenarios": n, "workers": args.workers}
    print(report["machine"])
    print(f"example bench campaign: {base['run']['duration']} simulated at {base['run']['sample_rate']}, logged at "
          f"{base['noise']['logging_rate']}, {n} scenarios, {args.workers} local workers; load average before: {load()}")
    rows = []
    runs = [("sampled-nonlinear truth (examples/bench_campaign.toml)", "bench_campaign.toml", None),
            ("linear truth (the same, [model] removed)", "linear_campaign.toml", None)]
    if not args.no_dask:
        runs.append((f"sampled-nonlinear truth, Dask on loopback ({args.workers} workers)", "bench_campaign.toml",
                     "dask"))
    for name, file, where in runs:
        out = folder / (file.removesuffix(".toml") + ("_dask" if where else "") + ".h5")
        cluster = DaskCluster(folder, args.workers) if where else None
        try:
            meter = CoreMeter(cluster.procs if cluster else ())
            summary = run_campaign(load_campaign(folder / file), out, workers=None if cluster else args.workers,
                                   scheduler=cluster.address if cluster else None, progress=meter.sample)
        finally:
            if cluster is not None:
                cluster.close()
        with h5py.File(out, "r") as f:
            models = {read_text(g["truth"].attrs["truth_model"]) for g in f["scenarios"].values() if "truth" in g}
        rows.append((name, summary, meter.cores, models))
        if where:
            local_out = folder / "bench_campaign.h5"
            report["dask_identical"] = identical(local_out, out)
            local_out.unlink()
            out.unlink()
        elif not (file == "bench_campaign.toml" and not args.no_dask):
            out.unlink()
        print(f"load average after: {load()}")
    print()
    print(f"{'run':58s} {'ran':>5s} {'failed':>6s} {'seconds':>8s} {'per minute':>10s} {'cores':>6s}  truth")
    report["runs"] = []
    for name, s, cores, models in rows:
        rate = 60 * s.ran / s.seconds
        print(f"{name:58s} {s.ran:5d} {s.failed:6d} {s.seconds:8.1f} {rate:10.0f} {cores:6.2f}  {','.join(sorted(models))}")
        stages = per_scenario(s)
        print("    CPU ms per scenario: " + ", ".join(f"{k} {v:.1f}" for k, v in stages.items()))
        report["runs"].append({"run": name, "ran": s.ran, "failed": s.failed, "seconds": s.seconds,
                               "per_minute": rate, "cores": cores, "cpu_ms_per_scenario": stages})
    ratio = report["runs"][1]["per_minute"] / report["runs"][0]["per_minute"]
    print(f"linear / sampled-nonlinear rate: {ratio:.2f}")
    report.update(ratio=ratio, load_after=load())
    if not args.no_dask:
        report["dask_ratio"] = report["runs"][2]["per_minute"] / report["runs"][0]["per_minute"]
        print(f"Dask / local rate, the example campaign: {report['dask_ratio']:.2f}; datasets identical: "
              f"{report['dask_identical']}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    if not args.dir:
        shutil.rmtree(folder, ignore_errors=True)
    return 0 if all(s.failed == 0 for _, s, _, _ in rows) and report.get("dask_identical", True) else 1


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenarios", type=int, default=1200, help="scenarios of runs (c) and (d)")
    ap.add_argument("--subset", type=int, default=60, help="scenarios of runs (a) and (b)")
    ap.add_argument("--quick", action="store_true", help="200 scenarios, a subset of 20")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--dir", help="folder for the datasets (default: a temporary one, removed)")
    ap.add_argument("--json", help="also write the figures here")
    ap.add_argument("--realistic", action="store_true",
                    help="the example bench campaign (sampled-nonlinear truth) against its linear twin")
    ap.add_argument("--no-dask", action="store_true", help="with --realistic: no run on a Dask cluster")
    args = ap.parse_args(argv)
    args.scenarios_given = any(a.startswith("--scenarios") for a in (argv if argv is not None else sys.argv[1:]))
    if args.realistic:
        return realistic(args)
    if args.quick:
        args.scenarios, args.subset = 200, 20

    from maglevsim.campaign import load_campaign, run_campaign
    from maglevsim.guideway.roughness import _GRID

    folder = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="maglevsim-bench-"))
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "base.toml").write_text(BASE)
    (folder / "campaign.toml").write_text(CAMPAIGN.format(n=args.scenarios))
    (folder / "subset.toml").write_text(CAMPAIGN.format(n=args.subset))
    report: dict = {"machine": machine(), "scenarios": args.scenarios, "subset": args.subset}
    print(report["machine"])
    print(f"scenario: 10 s at 2 kHz (20001 samples), stored ~3.2 MB; load average before: {load()}")
    if True:
        full = load_campaign(folder / "campaign.toml")
        sub = load_campaign(folder / "subset.toml")
        # (a) and (b): one process
        t_naive = naive(sub, range(args.subset), folder / "naive.h5")
        _GRID.clear()          # (b) sums its scenarios' roughness afresh, as (a) did, not from (a)'s blocks
        one = run_campaign(sub, folder / "serial.h5", workers=1)
        rows = [("(a) peer: run_scenario + h5py, 1 process", args.subset, t_naive, None),
                ("(b) campaign, workers=1 (this process)", one.ran, one.seconds, one)]
        print(f"load average after (a), (b): {load()}")
        # (c) local processes
        meter = CoreMeter()
        local = run_campaign(full, folder / "local.h5", workers=args.workers, progress=meter.sample)
        cores = {"c": meter.cores}
        rows.append((f"(c) campaign, {args.workers} local worker processes", local.ran, local.seconds, local))
        print(f"load average after (c): {load()}")
        # (d) Dask, workers under nannies (the default), then (e) without
        same_dask = True
        for key, nanny, name in (("d", True, "nanny"), ("e", False, "--no-nanny")):
            cluster = DaskCluster(folder, args.workers, nanny=nanny)
            try:
                meter = CoreMeter(cluster.procs)
                dask = run_campaign(full, folder / f"dask_{key}.h5", scheduler=cluster.address, progress=meter.sample)
                cores[key] = meter.cores
            finally:
                cluster.close()
            rows.append((f"({key}) campaign, Dask on loopback: scheduler + {args.workers} workers, {name}", dask.ran,
                         dask.seconds, dask))
            print(f"load average after ({key}): {load()}")
            same_dask = same_dask and identical(folder / "local.h5", folder / f"dask_{key}.h5")
            (folder / f"dask_{key}.h5").unlink()
        names = {f"{i:06d}" for i in range(args.subset)}
        subset_same = items(folder / "serial.h5", names)
        full_items = items(folder / "local.h5", names)
        same_serial = all(np.array_equal(v, full_items[k]) for k, v in subset_same.items()
                          if k.startswith("scenarios/"))
    peer_rate = 60 * args.subset / t_naive
    print()
    print(f"{'run':66s} {'scenarios':>9s} {'seconds':>8s} {'per minute':>10s} {'x peer':>7s}")
    report["runs"] = []
    for name, n, secs, summary in rows:
        rate = 60 * n / secs
        print(f"{name:66s} {n:9d} {secs:8.1f} {rate:10.0f} {rate / peer_rate:7.1f}")
        report["runs"].append({"run": name, "scenarios": n, "seconds": secs, "per_minute": rate,
                               "cpu_ms_per_scenario": per_scenario(summary) if summary else None})
    print()
    print("CPU time per scenario [ms] (workers' stages; commit = the parent's HDF5 writing):")
    for name, _, _, summary in rows[1:]:
        stages = per_scenario(summary)
        work = sum(v for k, v in stages.items() if k != "commit")
        text = ", ".join(f"{k} {v:.1f}" for k, v in stages.items())
        print(f"  {name[:3]} {text}; workers {work:.1f}, with commit {work + stages.get('commit', 0):.1f}")
    stages = per_scenario(local)
    work = sum(v for k, v in stages.items() if k != "commit")
    bound = 60e3 * min(args.workers, os.cpu_count() or 1) / (work + stages.get("commit", 0.0))
    print(f"bound from the stages' CPU time of (c) (pickling and pipes left out) on {os.cpu_count()} idle cores: "
          f"{bound:.0f} per minute")
    print("cores our processes got (CPU seconds per wall second): "
          + ", ".join(f"({k}) {v:.2f}" for k, v in cores.items()) + f" of {os.cpu_count()}")
    every = cores["c"] * local.seconds / local.ran * 1e3
    print(f"CPU of every process of (c) (the stages, the spool, the pool, the workers' start) per scenario: "
          f"{every:.1f} ms, at most {60e3 * min(args.workers, os.cpu_count() or 1) / every:.0f} per minute")
    print(f"(d), (e) datasets identical to (c)'s: {same_dask}; (b)'s scenarios identical to (c)'s: {same_serial}")
    report.update(bound_per_minute=bound, cores_used=cores, cpu_ms_every_process_c=every, dask_identical=same_dask, serial_identical=same_serial,
                  load_after=load())
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    if not args.dir:
        shutil.rmtree(folder, ignore_errors=True)
    return 0 if same_dask and same_serial else 1


if __name__ == "__main__":
    raise SystemExit(main())
