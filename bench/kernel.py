"""Throughput of the compiled batch kernel (issue 14) against today's numpy batch.

Run from the repository root (no ROS)::

    .venv/bin/python bench/kernel.py            # full: 1000 bodies, 5 runs per figure
    .venv/bin/python bench/kernel.py --quick    # smoke test: 20 bodies, a few seconds

Body-steps per second (median of the runs, min and max) of ``core.kernel.run_batch`` with
the numba backend (after a warm-up call that compiles or loads the cache) and the numpy
backend, next to ``core.batch.BatchPropagator`` (numpy, body frame, full tensor) in the
same run, for

1. ``rigid``: N bodies, RK4, full inertia tensor with products, a held torque (the plain
   rigid-body path: RK4 in principal axes, as the single-body ``Propagator``);
2. ``gyro0``: the same bodies through the gyrostat path (body frame, full tensor, the
   stage torque and wheel-momentum terms) with no wheels and no gravity gradient;
3. ``wheels+gg``: 4 wheels in a pyramid with motor torques and the gravity gradient.

Also the single-body ``Simulator`` per body-step (microsat: 4 wheels + gravity gradient,
and the plain rigid body) for reference. Before timing, the kernel's backends are checked
against each other (final states within 1e-12) or the script exits with status 1.
Target: >= 1e7 body-steps/s for numba (rigid, 1000 bodies, one core).
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))  # run from a plain checkout

from sdf_rotation_ros import batch_runs  # noqa: E402
from sdf_rotation_ros.config import build_config, default_values, load_params_file  # noqa: E402
from sdf_rotation_ros.core import kernel  # noqa: E402
from sdf_rotation_ros.core.batch import BatchPropagator  # noqa: E402
from sdf_rotation_ros.simulator import Simulator  # noqa: E402

FULL_I_B = [12.0, -1.5, 0.8, -1.5, 9.0, -0.6, 0.8, -0.6, 7.0]
TAU_B = (0.02, -0.01, 0.03)
TARGET = 1e7


def configs(n: int, wheels: bool) -> list:
    """``n`` runs, each with its own initial rate (and inertia scaled a little)."""
    rng = np.random.default_rng(14)
    if wheels:
        base = load_params_file(str(REPO / "config" / "microsat.yaml"))
    else:
        base = default_values()
        base["inertia"] = FULL_I_B
    out = []
    for _ in range(n):
        v = dict(base)
        v["inertia"] = [x * (1.0 + 0.05 * rng.uniform()) if i in (0, 4, 8) else x
                        for i, x in enumerate(base["inertia"])]
        v["initial_angular_velocity"] = list(rng.uniform(-0.05, 0.05, 3))
        out.append(build_config(v))
    return out


def inputs_for(model: kernel.BatchModel, n: int, wheels: bool) -> kernel.BatchInputs:
    nw = model.n_wheels
    tau = np.broadcast_to(np.array(TAU_B) * (1e-3 if wheels else 1.0), (n, 1, 3)).copy()
    motor = np.broadcast_to(np.array([1e-3, -5e-4, 2e-4, 0.0][:nw]), (n, 1, nw)).copy()
    return kernel.BatchInputs(np.zeros((n, 1), dtype=np.int64), tau, motor)


def rate(fn, runs: int, body_steps: int) -> list[float]:
    out = []
    for _ in range(runs):
        t = time.perf_counter()
        fn()
        out.append(body_steps / (time.perf_counter() - t))
    return out


def fmt(r: list[float]) -> str:
    return f"{statistics.median(r):12.4g} {min(r):12.4g} {max(r):12.4g}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke test: 20 bodies, 3 runs")
    ap.add_argument("--bodies", type=int, default=1000)
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args()
    n = 20 if args.quick else args.bodies
    runs = 3 if args.quick else args.runs
    steps_nb = 200 if args.quick else 10_000  # numba: ~1 s per run at 1e7 body-steps/s
    steps_np = 50 if args.quick else 500  # the numpy paths: shorter runs, same per step
    compiled = kernel.compiled_available()
    print(f"python {platform.python_version()}, numpy {np.__version__}, numba "
          f"{'yes' if compiled else 'NOT INSTALLED'}, {os.cpu_count()} CPUs; "
          f"load average {os.getloadavg()[0]:.2f} (a loaded machine lowers every figure)")
    print(f"N = {n} bodies; body-steps/s, median min max of {runs} runs\n")
    print(f"{'case':10} {'impl':14} {'median':>12} {'min':>12} {'max':>12}")
    medians: dict[tuple[str, str], float] = {}
    ok = True
    for case in ("rigid", "gyro0", "wheels+gg"):
        wheels = case == "wheels+gg"
        cfgs = configs(n, wheels)
        model = batch_runs.batch_model(cfgs)
        if case == "gyro0":
            model = replace(model, gyrostat=True)
        q0, w0, s0 = batch_runs.initial_state(cfgs)
        inp = inputs_for(model, n, wheels)
        res = {}
        for be in (("numba", "numpy") if compiled else ("numpy",)):
            steps = steps_nb if be == "numba" else steps_np
            kernel.run_batch(model, q0, w0, s0, inp, 2, backend=be)  # warm-up / compile
            res[be] = kernel.run_batch(model, q0, w0, s0, inp, steps_np, backend=be)
            args_ = (model, q0, w0, s0, inp, steps)
            r = rate(lambda a=args_, be=be: kernel.run_batch(*a, backend=be), runs, n * steps)
            medians[case, be] = statistics.median(r)
            print(f"{case:10} {'kernel ' + be:14} {fmt(r)}")
        if compiled:
            a, b = res["numba"], res["numpy"]
            err = max(np.abs(a.q_NB - b.q_NB).max(), np.abs(a.omega_B - b.omega_B).max())
            if err > 1e-12:
                print(f"FAILED: numba and numpy backends differ by {err:.3g}")
                ok = False
        if not wheels:
            bp = BatchPropagator(model.inertia_B, q0, w0, dt=model.dt)
            bp.set_torque(np.broadcast_to(TAU_B, (n, 3)))
            r = rate(lambda bp=bp: bp.step(steps_np), runs, n * steps_np)
            medians[case, "batch"] = statistics.median(r)
            print(f"{case:10} {'BatchPropagator':14} {fmt(r)}")
    for name, wheels in (("microsat", True), ("rigid", False)):
        cfg = configs(1, wheels)[0]
        sims = [Simulator(cfg) for _ in range(runs)]
        steps = 200 if args.quick else 5000
        r = rate(lambda sims=sims, k=steps: sims.pop().step(k), runs, steps)
        print(f"{'1 body':10} {'Sim ' + name:14} {fmt(r)}   "
              f"({1e6 / statistics.median(r):.2f} µs per body-step)")
    if compiled:
        nb, bp = medians["rigid", "numba"], medians["rigid", "batch"]
        print(f"\nRESULT kernel rigid numba {nb:.4g} body-steps/s = {nb / bp:.0f}x "
              f"BatchPropagator ({bp:.4g}); numpy backend "
              f"{medians['rigid', 'numpy']:.4g}; wheels+gg numba "
              f"{medians['wheels+gg', 'numba']:.4g}; target >= {TARGET:.0e}: "
              f"{'met' if nb >= TARGET else 'NOT met'}")
    else:
        print("\nRESULT numba is not installed: numpy backend only "
              f"({medians['rigid', 'numpy']:.4g} body-steps/s, BatchPropagator "
              f"{medians['rigid', 'batch']:.4g})")
    if ok:
        print("check: numba and numpy backends agree within 1e-12")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
