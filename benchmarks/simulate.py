"""Benchmark of maglevsim.simulate against scipy.signal.lsim and control.forced_response.

Run: ``python benchmarks/simulate.py`` (add ``--quick`` for a smaller run). On the paper's
34-state closed loop (Table 1, all 27 outputs, first-order hold) it prints, for

  (a) one record of 10^6 samples at 10 kHz,
  (b) a batch of 100 records of 2 x 10^4 samples,
  (c) one hour at 10 kHz streamed to HDF5 (36 x 10^6 samples, all outputs, float64),

and on the 12 channels a campaign logs (``c1..c4``, ``i1..i4``, ``a1..a4``), with lsim computing
the same 12 outputs (``C`` and ``D`` cut to their rows),

  (a12) one record of 10^6 samples,  (b12) a batch of 100 records of 2 x 10^4 samples,

the time per sample, the ratio against the peers run side by side in the same process, and the
largest error against lsim (relative to each output's peak); each time is the best of 7 runs for
maglevsim and of 2 for the peers. Beside (a12) and (b12) it prints the
limit it derives on this machine: per sample, the compiled recurrence alone, the output product
for 12 outputs alone (both on one thread over a chunk in the cache) and writing 12 floats into
fresh memory; for one record the slower of its two pipelined stages (the recurrence on one thread,
the product and its writes on the other), for a batch half the sum (every part on each of two
cores); and the CPU time of the run (both threads) against the sum, the figure a loaded machine
changes least.
``--no-hour`` skips (c). (c) runs in a child process so that
its peak memory (VmHWM) is its own; its error is checked against lsim over the first 2 x 10^5
samples, and its final state against the dense recurrence streamed over the whole hour.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np


def machine() -> str:
    cpu = "unknown cpu"
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next(line.split(":", 1)[1].strip() for line in f if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    import control
    import numba
    import scipy

    return (f"{platform.node()}: {cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, "
            f"numpy {np.__version__}, scipy {scipy.__version__}, control {control.__version__}, numba {numba.__version__}")


def guideway_input(t: np.ndarray, rng_heights: np.ndarray, speed: float = 20.0, spacing: float = 12.0,
                   l_v: float = 0.5, lam: float = 0.02) -> np.ndarray:
    """Girder offsets on two rails (a joint every ``spacing`` m), seen by the four corners.

    ``rng_heights`` (n_girders, 2) [m]: each girder's offset on the left and right rail; a joint
    is the step between neighbours with the cosine transition of eq. 19.
    """
    h = np.empty((t.size, 4))
    for k, (rail, behind) in enumerate(((0, 0.0), (0, l_v), (1, 0.0), (1, l_v))):
        x = speed * t - behind + spacing            # rear corners see the same rail l_v later
        j = np.floor(x / spacing).astype(int)
        s = np.clip((x - j * spacing) / lam, 0.0, 1.0)
        hi, lo = rng_heights[j, rail], rng_heights[j - 1, rail]
        h[:, k] = lo + (hi - lo) * 0.5 * (1 - np.cos(np.pi * s))
    return h


def peak_rss_mb() -> float:
    """This process's peak resident memory [MB]: VmHWM, which (unlike ru_maxrss, which Linux carries
    over an exec from the forking parent) belongs to this process image alone."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def error_vs(y, ref) -> float:
    return float(np.max(np.max(np.abs(y - ref), axis=0) / np.max(np.abs(ref), axis=0)))


#: Each timing is the best of its repeats (as ``timeit``): maglevsim's runs (0.1-0.3 s) of 7, the
#: peers' (5-15 s, which average a shared machine's bursts over their length) of 2.
REPEAT, PEER_REPEAT = 7, 2


def timed(f, repeat=1):
    best, out = np.inf, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def case_single(loop, N, quick):
    import control
    import scipy.signal

    from maglevsim import simulate

    rng = np.random.default_rng(1)
    t = np.arange(N) * 1e-4
    h = guideway_input(t, rng.normal(0, 0.3e-3, size=(int(20 * t[-1] / 12) + 5, 2)))
    simulate(loop, t[:100], h[:100])                 # compile once (cached on disk afterwards)
    t_ours, res = timed(lambda: simulate(loop, t, h), repeat=REPEAT)
    t_lsim, (_, y_lsim, _) = timed(lambda: scipy.signal.lsim((loop.A, loop.B, loop.C, loop.D), h, t), repeat=PEER_REPEAT)
    ss = loop.to_control()
    t_ctrl, fr = timed(lambda: control.forced_response(ss, t, h.T), repeat=PEER_REPEAT)
    err = error_vs(res.y, y_lsim)
    err_ctrl = error_vs(fr.outputs.T, y_lsim)
    return {"case": f"(a) one record, {N} samples", "samples": N, "ours_s": t_ours, "lsim_s": t_lsim,
            "control_s": t_ctrl, "err_vs_lsim": err, "control_err_vs_lsim": err_ctrl}


def case_batch(loop, B, N):
    import control
    import scipy.signal

    from maglevsim import simulate

    rng = np.random.default_rng(2)
    t = np.arange(N) * 1e-4
    hb = np.stack([guideway_input(t, rng.normal(0, 0.3e-3, size=(int(20 * t[-1] / 12) + 5, 2))) for _ in range(B)])
    simulate(loop, t[:100], hb[:2, :100])
    t_ours, res = timed(lambda: simulate(loop, t, hb), repeat=REPEAT)
    lsys = (loop.A, loop.B, loop.C, loop.D)
    t_lsim, refs = timed(lambda: [scipy.signal.lsim(lsys, hb[b], t)[1] for b in range(B)], repeat=PEER_REPEAT)
    ss = loop.to_control()
    t_ctrl, _ = timed(lambda: [control.forced_response(ss, t, hb[b].T) for b in range(B)], repeat=PEER_REPEAT)
    err = max(error_vs(res.y[b], refs[b]) for b in range(B))
    return {"case": f"(b) batch of {B} x {N} samples", "samples": B * N, "ours_s": t_ours, "lsim_s": t_lsim,
            "control_s": t_ctrl, "err_vs_lsim": err}


LOGGED = tuple(f"{p}{k}" for p in "cia" for k in range(1, 5))


def derived_limit(loop, n_out_samples: int, chunk: int = 8192) -> dict:
    """The per-sample cost [s] of the parts of a 12-output simulation, each alone, best of 7.

    ``recurrence``: the compiled modal scan over a chunk of ``chunk`` samples (scratch reused);
    ``product``: ``[z | u] @ [C; D]`` of those rows for the 12 outputs; ``write``: 12 floats a
    sample into fresh memory of ``n_out_samples`` samples (its page faults included).
    """
    import threadpoolctl

    from maglevsim.simulation import Stepper

    stepper = Stepper.build(loop, 1e-4, "foh", LOGGED)
    u = np.random.default_rng(4).normal(0, 1e-3, size=(chunk, 4))
    work = np.empty(stepper.work_size(chunk))
    y = np.empty((chunk, len(LOGGED)))
    with threadpoolctl.threadpool_limits(1, user_api="blas"):
        state = stepper.initial()
        rows, _ = stepper.scan(state, u, work=work)
        t_rec, _ = timed(lambda: stepper.scan(state, u, work=work), repeat=7)
        t_prod, _ = timed(lambda: stepper.output(rows, out=y), repeat=7)

    def write():
        out = np.empty((n_out_samples, len(LOGGED)))
        out.fill(1.0)
        return out

    t_write, _ = timed(write, repeat=3)
    return {"recurrence": t_rec / chunk, "product": t_prod / chunk, "write": t_write / n_out_samples}


def case_logged(loop, B, N):
    """(a12) with ``B`` None, else (b12): the 12 logged outputs, against lsim computing the same 12."""
    import scipy.signal

    from maglevsim import simulate

    rng = np.random.default_rng(5)
    t = np.arange(N) * 1e-4
    records = [guideway_input(t, rng.normal(0, 0.3e-3, size=(int(20 * t[-1] / 12) + 5, 2))) for _ in range(B or 1)]
    h = records[0] if B is None else np.stack(records)
    simulate(loop, t[:100], h[..., :100, :], outputs=LOGGED)
    t_ours, res = timed(lambda: simulate(loop, t, h, outputs=LOGGED), repeat=REPEAT)
    cpu = []
    for _ in range(3):
        c0 = time.process_time()
        simulate(loop, t, h, outputs=LOGGED)
        cpu.append(time.process_time() - c0)
    idx = loop.output_index(LOGGED)
    lsys = (loop.A, loop.B, loop.C[idx], loop.D[idx])
    t_lsim, refs = timed(lambda: [scipy.signal.lsim(lsys, u, t)[1] for u in records], repeat=PEER_REPEAT)
    ys = [res.y] if B is None else list(res.y)
    err = max(error_vs(y, ref) for y, ref in zip(ys, refs))
    # the same outputs computed with all 27 and selected
    every = simulate(loop, t, h).y[..., idx]
    same = float(np.max(np.abs(every - res.y)))
    samples = N * (B or 1)
    parts = derived_limit(loop, samples)
    cores = 1 if B is None else 2
    # one record: the recurrence and the output product (and its writes) pipelined on two threads,
    # bound by the slower stage; a batch: every part on each of two cores
    limit = (max(parts["recurrence"], parts["product"] + parts["write"]) if B is None
             else sum(parts.values()) / cores)
    name = f"(a12) one record, {N} samples, 12 outputs" if B is None else f"(b12) batch of {B} x {N} samples, 12 outputs"
    return {"case": name, "samples": samples, "ours_s": t_ours, "lsim_s": t_lsim, "err_vs_lsim": err,
            "vs_all_selected": same, "limit_s_per_sample": limit, "ours_cpu_s": min(cpu), "parts": parts, "cores": cores}


def hour_child(n_samples: int, path: str, chunk: int) -> None:
    """(c), in its own process: stream the hour to HDF5, then report time and peak memory."""
    import h5py
    import scipy.signal

    import maglevsim as ms
    from maglevsim.simulation import Stepper, simulate_to_hdf5

    loop = ms.closed_loop()
    dt = 1e-4
    heights = np.random.default_rng(3).normal(0, 0.3e-3, size=(int(20 * n_samples * dt / 12) + 5, 2))

    def chunks():
        for a in range(0, n_samples, chunk):
            yield guideway_input(np.arange(a, min(n_samples, a + chunk)) * dt, heights)

    ms.simulate(loop, np.arange(100) * dt, np.zeros((100, 4)))     # compile outside the timing
    t0 = time.perf_counter()
    simulate_to_hdf5(path, loop, dt, chunks(), n_samples)
    elapsed = time.perf_counter() - t0
    peak_mb = peak_rss_mb()
    t_input, _ = timed(lambda: [None for _ in chunks()])           # what generating the input costs
    W = min(200_000, n_samples)
    t = np.arange(W) * dt
    _, y_ref, _ = scipy.signal.lsim((loop.A, loop.B, loop.C, loop.D), guideway_input(t, heights), t)
    with h5py.File(path) as f:
        err = error_vs(f["signals"][:W], y_ref)
        x_final = f.attrs["x_final"]
        size_gb = f["signals"].size * 8 / 1e9
    # the whole hour again through the dense recurrence: the final states must agree
    dense = Stepper.build(loop, dt, "foh", method="dense")
    state = dense.initial()
    for u in chunks():
        _, state = dense.advance(state, u)
    drift = float(np.max(np.abs(dense.state_x(state) - x_final)) / np.max(np.abs(x_final)))
    print(json.dumps({"case": f"(c) one hour streamed to HDF5, {n_samples} samples", "samples": n_samples,
                      "ours_s": elapsed, "input_generation_s": t_input, "peak_rss_mb": peak_mb,
                      "written_gb": size_gb, "err_vs_lsim": err, "final_state_modal_vs_dense": drift}))


def case_hour(n_samples: int, chunk: int = 65536):
    with tempfile.TemporaryDirectory(dir=os.environ.get("BENCH_DIR")) as tmp:
        out = subprocess.run([sys.executable, __file__, "--hour-child", str(n_samples), os.path.join(tmp, "hour.h5"),
                              str(chunk)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a quick look, not the recorded figures)")
    ap.add_argument("--no-hour", action="store_true", help="skip (c), the hour streamed to HDF5")
    ap.add_argument("--hour-child", nargs=3, metavar=("N", "PATH", "CHUNK"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.hour_child:
        hour_child(int(args.hour_child[0]), args.hour_child[1], int(args.hour_child[2]))
        return

    import maglevsim as ms

    loop = ms.closed_loop()
    print(machine())
    print("load average (1, 5, 15 min): " + ", ".join(f"{x:.1f}" for x in os.getloadavg()))
    print(f"paper's closed loop: {loop.n_states} states, {len(loop.inputs)} inputs, {len(loop.outputs)} outputs, foh")
    rows = [case_single(loop, 10**5 if args.quick else 10**6, args.quick),
            case_batch(loop, 10 if args.quick else 100, 20_000)]
    for r in rows:
        us = 1e6 / r["samples"]
        print(f"{r['case']}: ours {r['ours_s']:.3f} s ({r['ours_s'] * us:.3f} us/sample); "
              f"lsim {r['lsim_s']:.2f} s ({r['lsim_s'] * us:.2f} us/sample) -> {r['lsim_s'] / r['ours_s']:.0f}x; "
              f"forced_response {r['control_s']:.2f} s -> {r['control_s'] / r['ours_s']:.0f}x; "
              f"max error vs lsim {r['err_vs_lsim']:.1e} of peak")
    for r in (case_logged(loop, None, 10**5 if args.quick else 10**6),
              case_logged(loop, 10 if args.quick else 100, 20_000)):
        us = 1e6 / r["samples"]
        p = {k: v * 1e9 for k, v in r["parts"].items()}
        ours = r["ours_s"] / r["samples"]
        print(f"{r['case']}: ours {r['ours_s']:.3f} s ({ours * 1e6:.3f} us/sample); "
              f"lsim (12 outputs) {r['lsim_s']:.2f} s ({r['lsim_s'] * us:.2f} us/sample) -> "
              f"{r['lsim_s'] / r['ours_s']:.0f}x; limit {r['limit_s_per_sample'] * 1e6:.3f} us/sample "
              f"(recurrence {p['recurrence']:.0f} + product {p['product']:.0f} + write {p['write']:.0f} ns"
              + (", on 2 cores" if r["cores"] == 2 else "; the slower of the two pipelined stages") + f") -> ours at "
              f"{ours / r['limit_s_per_sample']:.2f}x the limit; CPU {r['ours_cpu_s'] * us:.3f} us/sample, "
              f"{r['ours_cpu_s'] / r['samples'] / sum(r['parts'].values()):.2f}x the parts' sum; max error vs lsim {r['err_vs_lsim']:.1e} of peak; "
              f"vs all 27 outputs selected {r['vs_all_selected']:.1e}")
    if args.no_hour:
        return
    hour = case_hour(36_000 if args.quick else 36_000_000)
    print(f"{hour['case']}: {hour['ours_s']:.1f} s ({hour['ours_s'] / hour['samples'] * 1e6:.3f} us/sample, of which "
          f"input generation {hour['input_generation_s']:.1f} s), peak memory {hour['peak_rss_mb']:.0f} MB, "
          f"{hour['written_gb']:.2f} GB written; max error vs lsim (first 2e5 samples) {hour['err_vs_lsim']:.1e} of peak; "
          f"final state modal vs dense {hour['final_state_modal_vs_dense']:.1e}")


if __name__ == "__main__":
    main()
