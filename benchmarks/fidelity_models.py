"""Wall time of each fidelity model on the paper's run, as ratios to named peers in the same run.

The paper's run (1 mm at corner 2 from 2.5 s, 0.2 m/s, a 5 s record at 10 kHz: 50 001 outputs)
under ``linear``, ``sampled`` (1.82 kHz), ``nonlinear`` (Radau, rtol 1e-8) and
``sampled-nonlinear``; the peers are ``maglevsim.simulate`` on the paper's closed loop (exact,
first-order hold) and ``scipy.signal.lsim`` on the same system. Also: the accuracy of the
stepping of ``sampled-nonlinear`` against the brute force of the tests (a 30 ms window).

    python benchmarks/fidelity_models.py          # prints a markdown table for BENCHMARKS.md
"""

from __future__ import annotations

import os
import platform
import statistics
import sys
import time
import warnings

import numpy as np
import scipy.signal

import maglevsim as ms
from maglevsim.fidelity import UnphysicalMagnetWarning, magnet_law, simulate_model
from maglevsim.scenario import paper_scenario

warnings.simplefilter("ignore", UnphysicalMagnetWarning)


def timed(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def machine() -> str:
    cpu = platform.processor() or "unknown CPU"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores visible, Python {platform.python_version()}, {platform.system()}"


def main() -> int:
    p = ms.Parameters.paper()
    inp = paper_scenario().inputs()
    t, h = inp.t, inp.h
    loop = ms.closed_loop(p)
    rows = [("maglevsim.simulate (peer)", timed(lambda: ms.simulate(loop, t, h), 5)),
            ("scipy.signal.lsim (peer)", timed(lambda: scipy.signal.lsim((loop.A, loop.B, loop.C, loop.D), h, t), 3))]
    for model in ("linear", "sampled", "nonlinear", "sampled-nonlinear"):
        rows.append((f"simulate_model('{model}')", timed(lambda m=model: simulate_model(m, p, t, h), 3)))
    base = rows[0][1]
    print(f"Machine: {machine()}\n")
    print(f"Paper's run, {t.size} output samples (5 s at 10 kHz); median of 3-5 runs\n")
    print("| run | wall time [s] | ratio to maglevsim.simulate |")
    print("|---|---:|---:|")
    for name, sec in rows:
        print(f"| {name} | {sec:.3f} | {sec / base:.1f} |")

    sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))
    from fidelity_reference import brute_force_sampled, nonlinear_force

    tw = np.arange(0, 0.03, 1e-4)
    hw = ms.jump(tw, 2, 1e-3, 0.002, 1.0)
    C, _ = brute_force_sampled(p, tw, hw, sample_rate=1820.0, force=nonlinear_force(p, magnet_law(p, warn=False).F_0))
    print("\nsampled-nonlinear stepping against the brute force (1 mm jump at 1 m/s, 30 ms, 0.1 ms outputs)\n")
    print("| max_step | max clearance error / peak |")
    print("|---|---:|")
    for sub in (None, 5e-5, 2.5e-5):
        res = simulate_model("sampled-nonlinear", p, tw, hw, max_step=sub)
        err = np.max(np.abs(res.y[:, :4] - C)) / np.max(np.abs(C))
        print(f"| {'pieces (<= 0.1 ms)' if sub is None else f'{sub * 1e6:g} us'} | {err:.2e} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
