"""Benchmark of simulate() as an lsim for python-control and scipy.signal systems.

Run: ``python benchmarks/lsim.py`` (``--samples N``, default 200,001; ``--repeat R``, default 3).

The model is the paper's 34-state closed loop handed over as a ``control.StateSpace`` with its
channel names (what a python-control user has), driven by a 1 mm jump under corner 2 and
German low-disturbance-like random inputs on all four corners, at 20 kHz. Side by side in one
session, for the continuous system (first-order hold, all 27 outputs):

  (a) ``maglevsim.simulate(control_ss, t, u)``;
  (b) ``control.forced_response(control_ss, t, u.T)`` (the peer: python-control's own lsim);
  (c) ``scipy.signal.lsim((A, B, C, D), u, t)`` (the peer: scipy's lsim);

and for its exact discretization at the same step (``control.c2d``, zero-order hold):

  (d) ``maglevsim.simulate(control_dss, t, u)`` (the plain recurrence);
  (e) ``control.forced_response(control_dss, t, u.T)``;
  (f) ``scipy.signal.dlsim``.

It prints the best wall time of ``--repeat`` runs, the ratios against (a) and (d), the largest
difference of the outputs (relative to their largest value), and the load average.
"""

from __future__ import annotations

import argparse
import os
import time

import control
import numpy as np
import scipy.signal as sg

import maglevsim


def best(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200_001)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    cl = maglevsim.closed_loop(maglevsim.Parameters.paper())
    sys = control.ss(cl.A, cl.B, cl.C, cl.D, inputs=list(cl.inputs), outputs=list(cl.outputs))
    dt = 5e-5
    t = np.arange(args.samples) * dt
    rng = np.random.default_rng(1)
    u = np.cumsum(rng.normal(scale=1e-6, size=(t.size, 4)), axis=0)
    u[:, 1] += np.clip((t - 0.1) / 5e-3, 0, 1) * 1e-3
    rows = []
    ta, ya = best(lambda: maglevsim.simulate(sys, t, u).y, args.repeat)
    tb, yb = best(lambda: control.forced_response(sys, t, u.T).y.T, args.repeat)
    tc, yc = best(lambda: sg.lsim((cl.A, cl.B, cl.C, cl.D), u, t)[1], args.repeat)
    scale = np.abs(yb).max()
    rows += [("(a) maglevsim.simulate(control.StateSpace)", ta, ta, 0.0),
             ("(b) control.forced_response", tb, ta, np.abs(ya - yb).max() / scale),
             ("(c) scipy.signal.lsim", tc, ta, np.abs(ya - yc).max() / scale)]
    dsys = control.c2d(sys, dt)
    td, yd = best(lambda: maglevsim.simulate(dsys, t, u).y, args.repeat)
    te, ye = best(lambda: control.forced_response(dsys, t, u.T).y.T, args.repeat)
    tf, yf = best(lambda: sg.dlsim((dsys.A, dsys.B, dsys.C, dsys.D, dt), u, t)[1], args.repeat)
    scale = np.abs(ye).max()
    rows += [("(d) maglevsim.simulate(discrete StateSpace)", td, td, 0.0),
             ("(e) control.forced_response, discrete", te, td, np.abs(yd - ye).max() / scale),
             ("(f) scipy.signal.dlsim", tf, td, np.abs(yd - yf).max() / scale)]
    print(f"34-state closed loop, {cl.B.shape[1]} inputs, {cl.C.shape[0]} outputs, {t.size} samples at "
          f"{1 / dt:g} Hz, best of {args.repeat}")
    print(f"{'run':<46} {'s':>8} {'x (a)/(d)':>10} {'max rel diff':>13}")
    for name, sec, ref, diff in rows:
        print(f"{name:<46} {sec:8.3f} {sec / ref:10.1f} {diff:13.1e}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
