"""The magnetics device layer evaluates the environment once per instant (issue 22's cost):
the sun cells share one truth evaluation per batch, ω̇ at the IMU samples reads the field
from the block computed ahead; the readings and states are those of an evaluation per
cell and per sample, bit for bit."""

from __future__ import annotations

import math

from sim_helpers import make_simulator

from sdf_rotation_ros.core import quaternion as quat

R_500 = 6_878_137.0
INERTIA = [8.2, -0.35, 0.12, -0.35, 9.6, 0.21, 0.12, 0.21, 6.4]
TOPIC = "magnetorquers/command"
CELLS = [("css_px", (0.0, 1.0, 0.0), math.pi / 2), ("css_mx", (0.0, 1.0, 0.0), -math.pi / 2),
         ("css_py", (1.0, 0.0, 0.0), -math.pi / 2), ("css_my", (1.0, 0.0, 0.0), math.pi / 2),
         ("css_pz", (1.0, 0.0, 0.0), 0.0), ("fss", (1.0, 0.0, 0.0), math.pi)]


def values(**kw):
    v = {"application_point_names": [], "inertia": INERTIA, "orbit.radius": R_500,
         "orbit.inclination": 1.2, "orbit.raan": 0.3, "magnetic_field.model": "igrf",
         "sun.model": "ephemeris", "epoch": "2027-03-20T12:00:00Z",
         "initial_angular_velocity": [0.02, -0.01, 0.015]}
    names = [c[0] for c in CELLS]
    v["sun_sensor_names"] = names
    for (name, axis, angle), seed in zip(CELLS, range(1, 7), strict=True):
        p = f"sun_sensors.{name}"
        v.update({f"{p}.type": "fine" if name == "fss" else "coarse", f"{p}.rate": 10.0,
                  f"{p}.seed": seed,
                  f"{p}.orientation": list(quat.to_xyzw(quat.from_axis_angle(axis, angle)))})
    v.update(kw)
    return v


def counted(obj, attr, calls):
    f = getattr(obj, attr)

    def wrapper(*a, **k):
        calls[attr] = calls.get(attr, 0) + 1
        return f(*a, **k)
    setattr(obj, attr, wrapper)


def per_cell(sim):
    """Today's evaluation per cell: no reuse of the last batch's truth nor of the
    environment's last Sun and orbit positions."""
    hub, env = sim._devices, sim.environment
    if not hasattr(hub, "_sun_memo"):  # (a tree without the reuse: nothing to turn off)
        return
    truth, sun, orbit = hub._sun_truth, env._sun_position, env._orbit_positions

    def fresh(f, clear):
        def g(*a):
            clear()
            return f(*a)
        return g
    hub._sun_truth = fresh(truth, lambda: setattr(hub, "_sun_memo", None))
    env._sun_position = fresh(sun, lambda: setattr(env, "_memo_sun", None))
    env._orbit_positions = fresh(orbit, lambda: setattr(env, "_memo_r", None))


def test_the_sun_cells_share_one_environment_evaluation_per_batch_same_bits():
    """Six cells at 10 Hz over 3 min, the eclipse entry at 72 s included (the orbit starts
    1.77 rad past its node): one sun_N and one illumination call per batch of readings (not
    six), and the readings of an evaluation per cell, bit for bit, with readings taken
    every publication or every 7."""
    v = values(physics_rate=10.0, publish_rate=10.0, **{"orbit.argument_of_latitude": 1.77})
    for drain in (1, 7):
        runs, calls = [], {}
        for shared in (True, False):
            sim = make_simulator(0, **v)
            sim.record_invalid_readings(True)
            if shared:
                for attr in ("sun_N", "illumination"):
                    counted(sim.environment, attr, calls)
            else:
                per_cell(sim)
            out, batches = [], 0
            for _ in range(1800 // drain):
                sim.step(drain)
                out += sim.take_readings()
                batches += 1
            runs.append((out, sim.state(), sim.snapshot()["css_px_samples"]))
        assert runs[0] == runs[1]
        assert len(runs[0][0]) >= 6 * 1790
        assert calls == {"sun_N": batches, "illumination": batches}
        lit = [r.output for r in runs[0][0] if r.name == "css_pz"]
        assert min(lit) == 0.0 < max(lit)  # the eclipse and the Sun both seen
        shadow = sim.environment.illumination([r.stamp_ns * 1e-9 for r in runs[0][0]])
        assert shadow.max() == 1.0 and shadow.min() == 0.0  # sunlight, then the umbra


def test_omega_dot_at_the_imu_samples_reads_the_field_block_same_bits():
    """A held dipole, an IMU at every physics step (ω̇ with m × B at each sample): the
    field is evaluated once per 4096-step block for the steps' midpoints and once for
    their ends, not once per sample; state and readings equal those of the propagator
    calling the Environment directly (a one-row evaluation per sample), bit for bit."""
    v = values(physics_rate=100.0, imu_names=["imu"], **{"imus.imu.rate": 100.0},
               magnetometer_names=["mag"], **{"magnetometers.mag.rate": 100.0},
               magnetorquer_names=["mtq_x", "mtq_y", "mtq_z"],
               **{f"magnetorquers.mtq_{a}.axis": list(e) for a, e in
                  zip("xyz", ((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0)), strict=True)},
               **{f"magnetorquers.mtq_{a}.max_dipole": 0.5 for a in "xyz"})
    runs, calls = [], {}
    for direct in (False, True):
        sim = make_simulator(0, **v)
        if direct:
            sim._propagator.field_N = sim.environment.b_N
        else:
            counted(sim._propagator.field_N, "b_N", calls)
        sim.magnetorquer_command(0, TOPIC, ["mtq_x", "mtq_y"], [0.3, -0.4])
        sim.step(500)
        sim.magnetorquer_command(sim.time_ns, TOPIC, ["mtq_z"], [0.2])
        sim.step(5000)  # beyond one block of 4096 steps
        runs.append((sim.state(), sim.take_readings()))
    assert runs[0] == runs[1]
    assert sum(type(r).__name__ == "ImuReading" for r in runs[0][1]) == 5501
    assert calls == {"b_N": 4}  # midpoints and ends, two blocks each
