"""Cost of one propagation step: the pure-Python core against a plain numpy step.

Run from the repository root (no ROS, no PYTHONPATH needed)::

    .venv/bin/python bench/core_step.py            # full: 5 runs × 1e5 core steps
    .venv/bin/python bench/core_step.py --quick    # smoke test, a few seconds

Measures µs per step of ``Propagator.step(n)`` (rk4 and euler) for (a) the full inertia
tensor with products and constant torque of scenario ``e_full_inertia_torque`` and (b)
``diag(1, 2, 3)``, next to a straightforward numpy RK4 / Euler step of the same equations
(body frame, ``np.cross``, ``I @ w``, ``I_inv @ (...)``), and the numpy ``BatchPropagator``
per body-step for N = 10000 bodies. Before timing, the numpy step and the batch are
checked against the core (1000 steps, attitude and rate within 1e-12), or the script
exits with status 1. Median, min and max over the runs; time.perf_counter.
Target: RK4 ≤ 6 µs/step here (Basilisk's C++ RK4 step, one rigid body with external
torque, measured 11.6 µs on this machine).
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a plain checkout

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.batch import BatchPropagator
from sdf_rotation_ros.core.inertia import Inertia
from sdf_rotation_ros.core.propagator import Propagator

# Scenario e_full_inertia_torque (../shared/validation/scenarios), hard-coded.
FULL_I_B = [[12.0, -1.5, 0.8], [-1.5, 9.0, -0.6], [0.8, -0.6, 7.0]]
DIAG_I_B = [[1.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 3.0]]
Q0_NB = (0.9233805168766387, 0.10259783520851541, -0.3077935056255462, 0.20519567041703082)
OMEGA0_B = (0.1, -0.2, 0.3)
TAU_B = (0.02, -0.01, 0.03)
DT = 0.01
CASES = {"full": FULL_I_B, "diag123": DIAG_I_B}
INTEGRATORS = ("rk4", "euler")
CHECK_STEPS = 1000
CHECK_TOL = 1e-12


# --- the numpy baseline: one body, body frame, written the obvious way -------------------


def np_quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b`` (scalar first) as the matrix product ``L(a) @ b``.

    (Not ``np.cross`` for the vector part: one ``np.cross`` costs ~36 µs with numpy 2.4
    here, and the baseline should not be slower than it needs to be.)
    """
    aw, ax, ay, az = a
    return np.array(
        [[aw, -ax, -ay, -az], [ax, aw, -az, ay], [ay, az, aw, -ax], [az, -ay, ax, aw]]
    ) @ b


class NumpyBody:
    """Euler's equation in the body frame with numpy arrays; state ``q_NB``, ``omega_B``."""

    def __init__(self, inertia_B: list[list[float]], q0_NB, omega0_B, tau_B, dt: float):
        self.I_B = np.array(inertia_B, dtype=float)
        self.I_inv_B = np.linalg.inv(self.I_B)
        self.q_NB = np.array(q0_NB, dtype=float)
        self.q_NB /= np.linalg.norm(self.q_NB)
        self.omega_B = np.array(omega0_B, dtype=float)
        self.tau_B = np.array(tau_B, dtype=float)
        self.dt = dt

    def f(self, q: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q_dot = 0.5 * np_quat_multiply(q, np.concatenate(([0.0], w)))
        w_dot = self.I_inv_B @ (self.tau_B - np.cross(w, self.I_B @ w))
        return q_dot, w_dot

    def step_euler(self, n: int) -> None:
        q, w, dt = self.q_NB, self.omega_B, self.dt
        for _ in range(n):
            dq, dw = self.f(q, w)
            q = q + dt * dq
            q = q / np.linalg.norm(q)
            w = w + dt * dw
        self.q_NB, self.omega_B = q, w

    def step_rk4(self, n: int) -> None:
        q, w, dt = self.q_NB, self.omega_B, self.dt
        h2, h6 = 0.5 * dt, dt / 6.0
        for _ in range(n):
            aq, aw = self.f(q, w)
            bq, bw = self.f(q + h2 * aq, w + h2 * aw)
            cq, cw = self.f(q + h2 * bq, w + h2 * bw)
            dq, dw = self.f(q + dt * cq, w + dt * cw)
            q = q + h6 * (aq + 2.0 * (bq + cq) + dq)
            q = q / np.linalg.norm(q)
            w = w + h6 * (aw + 2.0 * (bw + cw) + dw)
        self.q_NB, self.omega_B = q, w

    def stepper(self, integrator: str) -> Callable[[int], None]:
        return self.step_rk4 if integrator == "rk4" else self.step_euler


# --- set-up, check, timing ---------------------------------------------------------------


def make_core(inertia_B, integrator: str) -> Propagator:
    p = Propagator(Inertia.from_matrix(inertia_B), Q0_NB, OMEGA0_B, DT, integrator)
    p.set_torque(TAU_B)
    return p


def make_numpy(inertia_B) -> NumpyBody:
    return NumpyBody(inertia_B, Q0_NB, OMEGA0_B, TAU_B, DT)


def batch_states(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Body 0 is the scenario itself; the others get perturbed attitudes, rates, torques."""
    rng = np.random.default_rng(1)
    q = np.array(Q0_NB) + 0.2 * rng.standard_normal((n, 4))
    w = np.array(OMEGA0_B) + 0.1 * rng.standard_normal((n, 3))
    tau = np.array(TAU_B) + 0.01 * rng.standard_normal((n, 3))
    q[0], w[0], tau[0] = Q0_NB, OMEGA0_B, TAU_B
    return q, w, tau


def make_batch(inertia_B, integrator: str, n: int) -> BatchPropagator:
    q, w, tau = batch_states(n)
    b = BatchPropagator(inertia_B, q, w, DT, integrator)
    b.set_torque(tau)
    return b


def check_agreement() -> None:
    """numpy step and batch (body 0) against the core after CHECK_STEPS; exit 1 if not."""
    failures = []
    worst_att = worst_rate = 0.0
    for case, inertia_B in CASES.items():
        for integrator in INTEGRATORS:
            core = make_core(inertia_B, integrator)
            core.step(CHECK_STEPS)
            q_ref, w_ref = core.state
            body = make_numpy(inertia_B)
            body.stepper(integrator)(CHECK_STEPS)
            batch = make_batch(inertia_B, integrator, 4)
            batch.step(CHECK_STEPS)
            for who, q, w in (
                ("numpy", body.q_NB, body.omega_B),
                ("batch", batch.q_NB[0], batch.omega_B[0]),
            ):
                att = quat.angle_between(q_ref, q)
                rate = float(np.max(np.abs(np.array(w_ref) - w)))
                worst_att, worst_rate = max(worst_att, att), max(worst_rate, rate)
                if not (att < CHECK_TOL and rate < CHECK_TOL):
                    failures.append(
                        f"{who} {case} {integrator}: attitude {att:.3g} rad, "
                        f"omega {rate:.3g} rad/s after {CHECK_STEPS} steps"
                    )
    if failures:
        sys.exit(
            "FAIL: numpy/batch and core disagree (limit "
            f"{CHECK_TOL:g}), comparison invalid:\n  " + "\n  ".join(failures)
        )
    print(
        f"check: numpy step and batch match the core after {CHECK_STEPS} steps, all cases: "
        f"worst attitude {worst_att:.1e} rad, omega {worst_rate:.1e} rad/s "
        f"(limit {CHECK_TOL:g})"
    )


def time_runs(setup: Callable[[], Callable[[int], None]], steps: int, runs: int,
              per: int = 1) -> list[float]:
    """µs per step (divided by ``per``) of ``runs`` fresh runs of ``steps`` steps each."""
    out = []
    for _ in range(runs):
        step = setup()
        t0 = time.perf_counter()
        step(steps)
        out.append((time.perf_counter() - t0) / (steps * per) * 1e6)
    return out


def fmt(us: list[float]) -> str:
    return f"{statistics.median(us):9.3f} {min(us):9.3f} {max(us):9.3f}"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5, help="timed runs per measurement (5)")
    ap.add_argument("--steps", type=int, default=100_000,
                    help="core steps per run (1e5); the numpy step does steps/10")
    ap.add_argument("--quick", action="store_true", help="smoke test: 3 runs, 1e4 steps")
    args = ap.parse_args(argv)
    runs, steps = args.runs, args.steps
    batch_n, batch_steps = 10_000, 20
    if args.quick:
        runs, steps, batch_n, batch_steps = 3, 10_000, 1_000, 5
    np_steps = max(steps // 10, 1)

    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}; runs={runs}, core steps/run={steps}, "
          f"numpy steps/run={np_steps}, batch N={batch_n} × {batch_steps} steps/run")
    check_agreement()

    print(f"\n{'case':8} {'integ':5} {'impl':6}   {'median':>9} {'min':>9} {'max':>9}"
          "   numpy/core   (µs per step; batch: µs per body-step)")
    medians: dict[tuple[str, str, str], float] = {}
    for case, inertia_B in CASES.items():
        for integrator in INTEGRATORS:
            core = time_runs(lambda i=inertia_B, g=integrator: make_core(i, g).step,
                             steps, runs)
            nump = time_runs(lambda i=inertia_B, g=integrator: make_numpy(i).stepper(g),
                             np_steps, runs)
            batch = time_runs(
                lambda i=inertia_B, g=integrator: make_batch(i, g, batch_n).step,
                batch_steps, runs, per=batch_n,
            )
            ratio = statistics.median(nump) / statistics.median(core)
            for impl, us in (("core", core), ("numpy", nump), ("batch", batch)):
                medians[case, integrator, impl] = statistics.median(us)
                extra = f"   {ratio:9.1f}x" if impl == "numpy" else ""
                print(f"{case:8} {integrator:5} {impl:6}   {fmt(us)}{extra}")

    rk4 = medians["full", "rk4", "core"]
    verdict = "meets" if rk4 <= 6.0 else "misses"
    print(
        f"\nRESULT core rk4 full-inertia {rk4:.2f} µs/step ({verdict} target ≤ 6 µs; "
        f"Basilisk C++ 11.6 µs), numpy single-body "
        f"{medians['full', 'rk4', 'numpy'] / rk4:.0f}x slower, numpy batch "
        f"{medians['full', 'rk4', 'batch']:.3f} µs/body-step at N={batch_n} "
        f"({rk4 / medians['full', 'rk4', 'batch']:.1f}x faster than the core per body)"
    )


if __name__ == "__main__":
    main()
