"""The magnetorquer flight software of ``examples/magnetic_laws.py`` in closed loop,
in-process, on the package's physics core and device models (no ROS, no bus):

- ``detumble``: B-dot on a 3U cubesat (4 kg, 0.1 x 0.1 x 0.34 m, long axis z; three
  0.2 A m² torquers on x, y, z) in a 500 km sun-synchronous orbit with IGRF-14, from
  10 °/s about a random axis to below 0.5 °/s per axis; the magnetometer (50 nT noise,
  2 µT per A m² of torquer coupling) read in the off window of a 1 s duty cycle
  (0.8 s on, read 0.1 s after switching off).
- ``sun``: after the detumble, spin-stabilised magnetic Sun pointing of the +X panel
  from six coarse sun sensors (cosine, ±X ±Y ±Z) and the gyro (white noise), through
  eclipses (fixed Sun at a beta angle of 20 °, so ~35 min of shadow per orbit).
- ``unloading``: the microsatellite of ``config/microsat.yaml`` (four wheels, gravity
  gradient) held 45 ° pitched off nadir in LVLH (a constant gravity-gradient torque
  about pitch) by a wheel PD, with and without the cross-product unloading law on three
  5 A m² torquers, for two orbits.

Run (figures in DIR; the numbers printed)::

    .venv/bin/python examples/magnetic_closed_loop.py detumble sun unloading --plot DIR

The spacecraft values are the example's own: the cubesat's are those of
``examples/cubesat_3u_magnetics.yaml`` (the node's, for ``fsw_ccsds_bdot.py``); the
microsat is ``config/microsat.yaml``'s with three 5 A m² torquers added here.
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import magnetic_laws as laws

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.core.gyrostat import (
    CircularGravityGradient,
    GyrostatPropagator,
    WheelSet,
)
from sdf_rotation_ros.core.inertia import Inertia
from sdf_rotation_ros.environment import Environment, parse_epoch
from sdf_rotation_ros.models.magnetometer import Magnetometer, MagnetometerSpec
from sdf_rotation_ros.models.orbit import CircularOrbit
from sdf_rotation_ros.models.sun_sensor import SunSensor, SunSensorSpec

EPOCH = "2027-01-01T00:00:00Z"
ORBIT = CircularOrbit(6878137.0, inclination=math.radians(97.4))  # 500 km SSO
DEG = math.pi / 180.0

CUBESAT_MASS = 4.0
CUBESAT_INERTIA = np.diag([CUBESAT_MASS / 12 * (0.1 ** 2 + 0.34 ** 2),
                           CUBESAT_MASS / 12 * (0.1 ** 2 + 0.34 ** 2),
                           CUBESAT_MASS / 12 * (0.1 ** 2 + 0.1 ** 2)])
CUBESAT_M_MAX = np.array([0.2, 0.2, 0.2])  # [A m²]

MICROSAT_INERTIA = np.array([[4.20, -0.05, 0.03], [-0.05, 3.90, 0.02], [0.03, 0.02, 2.80]])
MICROSAT_WHEEL_AXES = np.array([[0.816496476964, 0.0, 0.577350416216],
                                [0.0, 0.816496476964, 0.577350416216],
                                [-0.816496476964, 0.0, 0.577350416216],
                                [0.0, -0.816496476964, 0.577350416216]]).T  # 3 x 4
MICROSAT_J, MICROSAT_MAX_SPEED, MICROSAT_MAX_TORQUE = 4.77e-5, 628.3, 0.002
MICROSAT_M_MAX = np.array([5.0, 5.0, 5.0])


def sun_direction_N(beta: float = 20.0 * DEG) -> np.ndarray:
    """A fixed Sun at the beta angle ``beta`` [rad] from ORBIT's plane, in it along the
    ascending node (eclipse centred on u = 180°)."""
    o = ORBIT
    p = np.array([math.cos(o.raan), math.sin(o.raan), 0.0])
    q = np.array([-math.cos(o.inclination) * math.sin(o.raan),
                  math.cos(o.inclination) * math.cos(o.raan), math.sin(o.inclination)])
    return math.cos(beta) * p + math.sin(beta) * np.cross(p, q)


def environment() -> Environment:
    return Environment(parse_epoch(EPOCH), ORBIT, "igrf", "fixed", sun_direction_N())


def to_body(q_NB, v_N) -> np.ndarray:
    return np.array(quat.rotate_inertial_to_body(q_NB, v_N))


def q_BS_for(normal_B: np.ndarray) -> tuple[float, float, float, float]:
    """Sensor -> body rotation taking +z_S onto ``normal_B``."""
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(z, normal_B)
    if np.linalg.norm(axis) < 1e-12:
        return (1.0, 0.0, 0.0, 0.0) if normal_B[2] > 0 else (0.0, 1.0, 0.0, 0.0)
    return quat.from_axis_angle(axis / np.linalg.norm(axis),
                                math.acos(float(np.clip(normal_B @ z, -1, 1))))


# -- the cubesat ---------------------------------------------------------------------------
@dataclass
class CubesatRun:
    """A record per second: time [s], body rate [rad/s], +X-to-Sun angle [deg],
    illumination, mode."""

    t: list[float] = field(default_factory=list)
    omega: list[np.ndarray] = field(default_factory=list)
    sun_angle: list[float] = field(default_factory=list)
    lit: list[float] = field(default_factory=list)
    mode: list[str] = field(default_factory=list)
    dipole: list[np.ndarray] = field(default_factory=list)


class Cubesat:
    """The 3U plant (RK4 at ``physics_rate``), its magnetometer, six coarse sun sensors,
    a gyro, and the duty cycle."""

    def __init__(self, seed: int = 7, physics_rate: float = 10.0,
                 omega0_deg_s: float = 10.0) -> None:
        rng = np.random.default_rng(seed)
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        q0 = quat.normalize(rng.normal(size=4))
        self.env = environment()
        self.prop = GyrostatPropagator(
            Inertia.from_matrix(CUBESAT_INERTIA.tolist()), q0,
            tuple(omega0_deg_s * DEG * axis), 1.0 / physics_rate, "rk4", 10.0,
            WheelSet([], [], [], [], [], [], []),
            gravity_gradient=CircularGravityGradient.of_orbit(
                ORBIT.mu, ORBIT.radius, ORBIT.inclination, ORBIT.raan, ORBIT.u0),
            field_N=self.env.b_N)
        self.physics_rate = physics_rate
        self.mag = Magnetometer(MagnetometerSpec(
            "mag", 1.0, noise=50e-9, seed=seed + 1,
            torquer_coupling=((2e-6, 0.0, 0.0), (0.0, 2e-6, 0.0), (0.0, 0.0, 2e-6))))
        self.css = [SunSensor(SunSensorSpec(f"css{i}", "coarse", 1.0, q_BS_for(n),
                                            noise=0.005, seed=seed + 10 + i))
                    for i, n in enumerate(laws.CSS_NORMALS)]
        self.gyro_rng = np.random.default_rng(seed + 100)
        self.gyro_noise = 1e-4  # [rad/s] 1σ
        self.dipole = np.zeros(3)

    @property
    def t(self) -> float:
        return self.prop.t

    def advance(self, dt: float) -> None:
        self.prop.step(round(dt * self.physics_rate))

    def hold(self, m_B: np.ndarray) -> None:
        self.dipole = np.asarray(m_B, float)
        self.prop.set_dipole(tuple(self.dipole))

    def environment_at(self, t_s: np.ndarray) -> None:
        """The environment at the sampling times ``t_s`` [s], in one vectorised call each
        (the readings below are at ``t_s[k]`` for the k-th reading)."""
        self._b_N, self._sun_N = self.env.b_N(t_s), self.env.sun_N(t_s)
        self._lit = self.env.illumination(t_s)

    def read(self, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Magnetometer [T], gyro [rad/s] and the six coarse sun sensors at sample k."""
        q = self.prop.q
        b = self.mag.sample(to_body(q, self._b_N[k]), self.dipole)[0]
        gyro = np.array(self.prop.w) + self.gyro_noise * self.gyro_rng.normal(size=3)
        s_B, lit = to_body(q, self._sun_N[k]), float(self._lit[k])
        return b, gyro, np.array([c.sample(s_B, lit).output for c in self.css])

    def truth(self, k: int) -> tuple[np.ndarray, float, float]:
        """Body rate [rad/s], +X-to-Sun angle [deg], illumination at sample k."""
        s_B = to_body(self.prop.q, self._sun_N[k])
        return (np.array(self.prop.w), math.degrees(math.acos(float(np.clip(s_B[0], -1, 1)))),
                float(self._lit[k]))


def run_cubesat(duration_s: float, sun_after_detumble: bool, seed: int = 7,
                physics_rate: float = 10.0, spin_rate: float = 2.0 * DEG,
                k_sun: float = 1e-3, k_spin: float = 5e-3,
                detumbled_deg_s: float = 0.5, period_s: float = 1.0,
                omega0_deg_s: float = 10.0) -> CubesatRun:
    """B-dot (``period_s``, on for 0.8 of it, sensors read at 0.9 of it); with
    ``sun_after_detumble`` the Sun acquisition law takes over once every axis is below
    ``detumbled_deg_s`` (gyro), with the same duty cycle (its B read in the off
    window). ``omega0_deg_s``: the initial rate about the random axis."""
    sat = Cubesat(seed, physics_rate, omega0_deg_s)
    bdot = laws.BdotDetumbler(CUBESAT_M_MAX, period_s, 0.8 * period_s)
    sun_law = laws.SunAcquisition(CUBESAT_INERTIA, CUBESAT_M_MAX, spin_rate, k_sun, k_spin)
    run = CubesatRun()
    mode = "detumble"
    command = np.zeros(3)
    periods = round(duration_s / period_s)
    sat.environment_at((np.arange(periods) + 0.9) * period_s)
    for k in range(periods):
        sat.hold(command)
        sat.advance(0.8 * period_s)
        sat.hold(np.zeros(3))
        sat.advance(0.1 * period_s)
        t = sat.t
        b, omega, css = sat.read(k)
        if mode == "detumble":
            bdot.measure(t, b)
            command = bdot.command
            if sun_after_detumble and np.max(np.abs(omega)) < detumbled_deg_s * DEG:
                mode = "sun"
        else:
            command = sun_law.dipole(omega, laws.coarse_sun_vector(css), b)
        w, angle, lit = sat.truth(k)
        run.t.append(t)
        run.omega.append(w)
        run.sun_angle.append(angle)
        run.lit.append(lit)
        run.mode.append(mode)
        run.dipole.append(command.copy())
        sat.advance(0.1 * period_s)
    return run


def last_crossing(t: np.ndarray, ok: np.ndarray) -> float:
    """First time after which ``ok`` holds to the end; inf when the last is not ok."""
    if not ok[-1]:
        return math.inf
    bad = np.nonzero(~ok)[0]
    return float(t[0] if bad.size == 0 else t[bad[-1] + 1])


# -- the microsat --------------------------------------------------------------------------
@dataclass
class UnloadingRun:
    t: np.ndarray
    pointing_deg: np.ndarray
    wheel_fraction: np.ndarray  # (n, 4): |Omega_i| / max_speed
    unloading: bool


def q_target(t: float, q_LR: tuple) -> np.ndarray:
    return np.array(quat.multiply(ORBIT.q_NL(t), q_LR))


def run_unloading(duration_s: float, unloading: bool, pitch_deg: float = 45.0,
                  physics_rate: float = 10.0, control_rate: float = 2.0,
                  gain: float = 1e-3, seed: int = 3) -> UnloadingRun:
    """The microsat held at ``pitch_deg`` about y_L off LVLH by the wheel PD (estimate:
    truth + 2 arcsec attitude and 1e-6 rad/s rate noise); with ``unloading``
    ``m = k (h_w × B)/|B|²`` from a 50 nT magnetometer."""
    rng = np.random.default_rng(seed)
    env = environment()
    q_LR = quat.from_axis_angle((0.0, 1.0, 0.0), pitch_deg * DEG)
    q0 = q_target(0.0, q_LR)
    omega_ref = np.array(quat.rotate_inertial_to_body(
        quat.conjugate(q_LR), ORBIT.omega_LN_L()))  # constant in body
    n = MICROSAT_WHEEL_AXES.shape[1]
    wheels = WheelSet([tuple(a) for a in MICROSAT_WHEEL_AXES.T], [MICROSAT_J] * n,
                      [MICROSAT_MAX_TORQUE] * n, [MICROSAT_MAX_SPEED] * n, [0.0] * n,
                      [0.0] * n, [0.0] * n)
    prop = GyrostatPropagator(
        Inertia.from_matrix(MICROSAT_INERTIA.tolist()), tuple(q0), tuple(omega_ref),
        1.0 / physics_rate, "rk4", 10.0, wheels,
        gravity_gradient=CircularGravityGradient.of_orbit(
            ORBIT.mu, ORBIT.radius, ORBIT.inclination, ORBIT.raan, ORBIT.u0),
        field_N=env.b_N)
    pd = laws.WheelPd(MICROSAT_INERTIA, MICROSAT_WHEEL_AXES, [MICROSAT_J] * n,
                      max_torque=MICROSAT_MAX_TORQUE)
    mag = Magnetometer(MagnetometerSpec("mag", control_rate, noise=50e-9, seed=seed + 1))
    chunk = round(physics_rate / control_rate)
    steps = round(duration_s * control_rate)
    ts, errs, fr = np.empty(steps), np.empty(steps), np.empty((steps, n))
    b_N = env.b_N(np.arange(steps) * (chunk / physics_rate)) if unloading else None
    sigma_q = 2.0 / 3600 * DEG
    for k in range(steps):
        t = prop.t
        q, w, speeds = np.array(prop.q), np.array(prop.w), prop.speeds
        q_ref = q_target(t, q_LR)
        ts[k], errs[k] = t, math.degrees(laws.qangle(q, q_ref))
        fr[k] = np.abs(speeds) / MICROSAT_MAX_SPEED
        q_est = laws.qmul(q, np.concatenate(([1.0], 0.5 * sigma_q * rng.normal(size=3))))
        w_est = w + 1e-6 * rng.normal(size=3)
        if unloading:
            b = mag.sample(to_body(q, b_N[k]))[0]
            m = laws.unloading_dipole(pd.wheel_momentum_B(speeds), b, gain, MICROSAT_M_MAX)
            prop.set_dipole(tuple(m))
        prop.set_motor_commands(pd.motor_torques(q_est / np.linalg.norm(q_est), w_est,
                                                 q_ref, omega_ref, speeds).tolist())
        prop.step(chunk)
    return UnloadingRun(ts, errs, fr, unloading)


# -- figures -------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str, grid=()) -> None:
    """``fig`` (its ``grid`` axes gridded) to the PNG ``path``, directories made."""
    for a in grid:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def plot_detumble(run: CubesatRun, path: str) -> None:
    plt = _plt()
    t = np.array(run.t) / ORBIT.period
    w = np.degrees(np.array(run.omega))
    fig, ax = plt.subplots(figsize=(8, 4))
    for i, name in enumerate("xyz"):
        ax.plot(t, w[:, i], lw=0.8, label=f"ω_{name}")
    ax.axhline(0.5, color="k", ls=":", lw=0.8)
    ax.axhline(-0.5, color="k", ls=":", lw=0.8, label="±0.5 °/s")
    ax.set_xlabel("time [orbits]")
    ax.set_ylabel("body rate [°/s]")
    ax.set_title("B-dot detumble, 3U cubesat, 3 × 0.2 A m², IGRF, 500 km SSO")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right")
    _save(fig, path)


def plot_sun(run: CubesatRun, path: str) -> None:
    plt = _plt()
    t = np.array(run.t) / ORBIT.period
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    ax.plot(t, run.sun_angle, lw=0.8, label="+X to Sun")
    ax.axhline(10.0, color="k", ls=":", lw=0.8, label="10°")
    dark = np.array(run.lit) < 0.5
    ax.fill_between(t, 0, 180, where=dark, color="0.85", label="eclipse")
    ax.set_ylim(0, 180)
    ax.set_ylabel("angle [°]")
    ax.legend(loc="upper right")
    ax.set_title("Magnetic Sun acquisition after the detumble (coarse sun sensors + gyro)")
    w = np.degrees(np.array(run.omega))
    for i, name in enumerate("xyz"):
        ax2.plot(t, w[:, i], lw=0.8, label=f"ω_{name}")
    ax2.set_ylabel("body rate [°/s]")
    ax2.set_xlabel("time [orbits]")
    ax2.legend(loc="upper right")
    _save(fig, path, (ax, ax2))


def plot_unloading(runs: list[UnloadingRun], path: str) -> None:
    plt = _plt()
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    for run, style in zip(runs, ("-", "--"), strict=True):
        t = run.t / ORBIT.period
        label = "with unloading" if run.unloading else "without"
        ax.plot(t, 100 * run.wheel_fraction.max(axis=1), style, lw=1.0,
                label=f"max over the wheels, {label}")
        ax2.semilogy(t, np.maximum(run.pointing_deg, 1e-5), style, lw=0.6, label=label)
    ax.axhline(50.0, color="k", ls=":", lw=0.8, label="50 % of max_speed")
    ax.set_ylabel("wheel speed [% of max]")
    ax.legend(loc="upper left")
    ax.set_title("Momentum unloading, microsat 45° off nadir, gravity gradient")
    ax2.axhline(0.05, color="k", ls=":", lw=0.8, label="0.05°")
    ax2.set_ylabel("pointing error [°]")
    ax2.set_xlabel("time [orbits]")
    ax2.legend(loc="upper right")
    _save(fig, path, (ax, ax2))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("what", nargs="+", choices=("detumble", "sun", "unloading"))
    parser.add_argument("--plot", metavar="DIR", help="write the figures (PNG) here")
    args = parser.parse_args()
    period = ORBIT.period
    if "detumble" in args.what:
        run = run_cubesat(3.0 * period, False)
        t = np.array(run.t)
        ok = np.max(np.abs(np.array(run.omega)), axis=1) < 0.5 * DEG
        t_det = last_crossing(t, ok)
        print(f"detumble: below 0.5 deg/s per axis from {t_det:.0f} s = "
              f"{t_det / period:.2f} orbits; final max rate "
              f"{np.degrees(np.max(np.abs(run.omega[-1]))):.3f} deg/s")
        if args.plot:
            plot_detumble(run, f"{args.plot}/example_bdot_rates.png")
    if "sun" in args.what:
        run = run_cubesat(5.0 * period, True)
        report_sun(run)
        if args.plot:
            plot_sun(run, f"{args.plot}/example_sun_acquisition.png")
    if "unloading" in args.what:
        runs = [run_unloading(2.0 * period, True), run_unloading(2.0 * period, False)]
        for r in runs:
            print(f"unloading={r.unloading}: max pointing error "
                  f"{r.pointing_deg[r.t > 60].max():.4f} deg after 60 s; max wheel "
                  f"{100 * r.wheel_fraction.max():.1f} % of max_speed")
        if args.plot:
            plot_unloading(runs, f"{args.plot}/example_unloading.png")
    return 0


def report_sun(run: CubesatRun) -> None:
    t = np.array(run.t)
    angle, lit = np.array(run.sun_angle), np.array(run.lit)
    start = t[run.mode.index("sun")] if "sun" in run.mode else math.inf
    sunny = lit > 0.99
    ok = (angle < 10.0) | ~sunny
    print(f"sun: acquisition starts at {start / ORBIT.period:.2f} orbits; within 10 deg "
          f"(sunlit) from {last_crossing(t, ok) / ORBIT.period:.2f} orbits; last orbit "
          f"max {angle[sunny & (t > t[-1] - ORBIT.period)].max():.2f} deg in sunlight")


if __name__ == "__main__":
    sys.exit(main())
