"""plot's magnetics figures (issue 22, no ROS node): a bag written by ``propagate`` with a
magnetometer mounted 90° about z, a coarse and a fine sun sensor facing +x_B, two
magnetorquers (one clipped) and two wheels, on an orbit that enters the Earth's penumbra
and umbra during the run. Each figure is drawn, and its series are checked against the
truth computed here with scipy's rotations from the run's own Environment, within
tolerances that a wrong frame (B_B for B_S, the body z axis for a mount) would break."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from sdf_rotation_ros.bags import BagWriter, cdr
from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.figures import magnetics as mg
from sdf_rotation_ros.models.orbit import EARTH_MU
from sdf_rotation_ros.simulator import build_environment
from sdf_rotation_ros.tools import plot, propagate

DURATION = 40.0
S45 = math.sqrt(0.5)
WHEEL_J = {"w1": 1.0e-4, "w2": 2.0e-4}
WHEEL_AXES = {"w1": (0.0, 0.0, 1.0), "w2": (0.0, 0.6, 0.8)}
MTQ_AXES = {"mtq_x": (1.0, 0.0, 0.0), "mtq_y": (0.0, 1.0, 0.0)}
PARAMS = {
    "inertia": [0.05, 0.0, 0.0, 0.0, 0.05, 0.0, 0.0, 0.0, 0.01], "publish_rate": 10.0,
    "physics_rate": 50.0, "application_point_names": [], "orbit.radius": 6_878_137.0,
    "orbit.inclination": 0.9, "magnetic_field.model": "dipole", "sun.model": "ephemeris",
    "epoch": "2027-03-20T12:00:00Z", "initial_angular_velocity": [0.02, -0.01, 0.03],
    "magnetorquer_names": list(MTQ_AXES),
    **{f"magnetorquers.{n}.axis": list(a) for n, a in MTQ_AXES.items()},
    "magnetorquers.mtq_x.max_dipole": 0.2, "magnetorquers.mtq_y.max_dipole": 0.2,
    # 90° about z (x, y, z, w): B_S = (B_B,y, −B_B,x, B_B,z), far from B_B
    "magnetometer_names": ["mag"], "magnetometers.mag.rate": 5.0,
    "magnetometers.mag.orientation": [0.0, 0.0, S45, S45],
    # +z_S onto +x_B: 90° about y
    "sun_sensor_names": ["css", "fss"], "sun_sensors.css.type": "coarse",
    "sun_sensors.css.rate": 5.0, "sun_sensors.css.orientation": [0.0, S45, 0.0, S45],
    "sun_sensors.fss.type": "fine", "sun_sensors.fss.rate": 5.0, "sun_sensors.fss.seed": 1,
    "sun_sensors.fss.orientation": [0.0, S45, 0.0, S45], "sun_sensors.fss.field_of_view": 1.2,
    "wheel_names": list(WHEEL_J),
    **{f"wheels.{n}.axis": list(WHEEL_AXES[n]) for n in WHEEL_J},
    **{f"wheels.{n}.spin_inertia": j for n, j in WHEEL_J.items()},
}
SCHEDULE = """\
- {t: 0.0, magnetorquers: {mtq_x: 0.1}}
- {t: 0.0, wheels: {w1: 0.0001, w2: -0.00005}}
- {t: 15.0, magnetorquers: {mtq_y: -0.3}}
"""


def _write_params(path: Path, values: dict) -> Path:
    path.write_text(yaml.safe_dump({"attitude_sim": {"ros__parameters": values}}))
    return path


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The bag, the params file and the run's Environment (the Simulator's own)."""
    tmp = tmp_path_factory.mktemp("magplot")
    values = dict(PARAMS)
    probe = build_config(load_params_file(str(_write_params(tmp / "p.yaml", values))))
    t = np.arange(0.0, probe.orbit.period, 1.0)
    entry = t[np.flatnonzero(build_environment(probe).illumination(t) < 1.0)[0]]
    # start 10 s before the shadow: penumbra, then umbra, within the run
    values["orbit.argument_of_latitude"] = float(probe.orbit.mean_motion * (entry - 10.0))
    params = _write_params(tmp / "p.yaml", values)
    (tmp / "s.yaml").write_text(SCHEDULE)
    bag = tmp / "bag"
    assert propagate.main(["--params-file", str(params), "--commands", str(tmp / "s.yaml"),
                           "--duration", str(DURATION), "--output", str(bag), "--quiet"]) == 0
    config = build_config(load_params_file(str(params)))
    return tmp, bag, params, config, build_environment(config)


@pytest.fixture(scope="module")
def data(run):
    _, bag, _, config, _ = run
    r = plot.load_bag(str(bag))
    return mg.load_magnetics(str(bag), [r.t0_ns + round(t * 1e9) for t in r.t_s], r.q_NB,
                             config)


def _r_BN(q_NB):
    """R_BN per row from q_NB (w, x, y, z) with scipy (x, y, z, w): independent code."""
    return Rotation.from_quat(np.asarray(q_NB)[:, [1, 2, 3, 0]]).inv()


def _r_SB(orientation_xyzw):
    return Rotation.from_quat(orientation_xyzw).inv()


def _truth_q(data, t):
    t_true, q = data.truth
    idx = np.searchsorted(np.round(t_true * 1e9), np.round(t * 1e9))
    assert np.array_equal(np.round(t_true[idx] * 1e9), np.round(t * 1e9))  # same stamps
    return q[idx]


def _nontrivial_png(path: Path) -> None:
    from matplotlib.image import imread

    assert path.stat().st_size > 10_000, path
    img = imread(path)
    assert img.shape[0] > 200 and img.shape[1] > 500
    assert float(np.std(img[..., :3])) > 0.02, path  # more than a blank canvas


def test_plot_draws_every_magnetics_figure_of_a_propagated_bag(run, capsys):
    tmp, bag, params, _, _ = run
    out = tmp / "figs"
    assert plot.main([str(bag), "--params-file", str(params), "--output", str(out)]) == 0, \
        capsys.readouterr().err
    names = {p.name for p in out.glob("*.png")}
    new = {f"bag_{k}.png" for k in ("magnetometer_mag", "magnetic_field", "sun_sensors",
                                    "magnetorquers", "momentum_unloading")}
    assert new <= names, names
    for n in new:
        _nontrivial_png(out / n)
    # without the parameter file there is no truth: only the dipoles are drawn
    out2 = tmp / "figs_noparams"
    assert plot.main([str(bag), "--output", str(out2)]) == 0, capsys.readouterr().err
    names2 = {p.name for p in out2.glob("*.png")}
    assert "bag_magnetorquers.png" in names2 and not (new - {"bag_magnetorquers.png"}) & names2


def test_the_magnetometer_series_is_the_field_in_sensor_axes(run, data):
    _, _, _, _, env = run
    s = mg.magnetometer_series(data, env, "mag")
    assert len(s.t_s) == int(DURATION * 5) + 1
    b_B = _r_BN(_truth_q(data, s.t_s)).apply(env.b_N(s.t_s))
    b_S = _r_SB(PARAMS["magnetometers.mag.orientation"]).apply(b_B)
    scale = float(np.max(np.abs(b_S)))  # ~3e-5 T
    assert np.max(np.abs(s.truth_S - b_S)) < 1e-12 * scale
    assert np.max(np.abs(s.measured_S - b_S)) < 1e-12 * scale  # a perfect sensor
    assert np.max(np.abs(s.residual_S)) < 1e-12 * scale
    # a wrong frame would be far outside that: B_B is not B_S, nor is B_N
    assert np.max(np.abs(b_B - b_S)) > 0.3 * scale
    assert np.max(np.abs(env.b_N(s.t_s) - b_S)) > 0.3 * scale


def test_the_field_along_the_orbit_has_the_magnetometers_magnitude(run, data):
    env = run[4]
    f = mg.field_along_orbit(data, env)
    assert np.array_equal(f.t_s, data.truth[0])
    t_m, b_meas = data.magnetometers["mag"]
    k = np.searchsorted(np.round(f.t_s * 1e9), np.round(t_m * 1e9))
    # |B| is frame-free: the model's at the pose stamps equals the sensor's
    assert np.allclose(f.b_norm[k], np.linalg.norm(b_meas, axis=1), rtol=1e-12, atol=0.0)
    assert np.allclose(f.b_norm, np.linalg.norm(f.b_N, axis=1), rtol=1e-15)
    r = PARAMS["orbit.radius"]
    assert f.period_s == pytest.approx(2.0 * math.pi * math.sqrt(r ** 3 / EARTH_MU), rel=1e-12)


def test_the_sun_sensor_series_are_the_sun_in_sensor_axes(run, data):
    _, _, _, _, env = run
    r_SB = _r_SB(PARAMS["sun_sensors.fss.orientation"])
    fine = mg.sun_sensor_series(data, env, "fss")
    assert fine.kind == "fine" and len(fine.t_s) > 10
    s_S = r_SB.apply(_r_BN(_truth_q(data, fine.t_s)).apply(env.sun_N(fine.t_s)))
    s_S /= np.linalg.norm(s_S, axis=1, keepdims=True)
    assert np.max(np.abs(fine.truth - s_S)) < 1e-12
    assert np.max(np.abs(fine.measured - s_S)) < 1e-12  # noise 0
    assert np.max(np.abs(fine.measured - _r_BN(_truth_q(data, fine.t_s)).apply(
        env.sun_N(fine.t_s)))) > 0.5  # the body-axes vector is not the sensor's
    assert np.all(env.illumination(fine.t_s) > 0.0)  # none published in umbra

    coarse = mg.sun_sensor_series(data, env, "css")
    assert coarse.kind == "coarse" and len(coarse.t_s) == int(DURATION * 5) + 1
    sun_B = _r_BN(_truth_q(data, coarse.t_s)).apply(env.sun_N(coarse.t_s))
    cos_theta = r_SB.apply(sun_B)[:, 2] / np.linalg.norm(sun_B, axis=1)
    expect = np.maximum(0.0, cos_theta) * env.illumination(coarse.t_s)
    assert np.max(np.abs(coarse.truth - expect)) < 1e-12
    assert np.max(np.abs(coarse.measured - expect)) < 1e-12
    assert expect[0] > 0.9 and expect[-1] == 0.0  # lit at the start, umbra at the end
    wrong = np.maximum(0.0, sun_B[:, 2] / np.linalg.norm(sun_B, axis=1))  # unmounted cell
    assert np.max(np.abs(wrong - expect)) > 0.5


def test_the_eclipse_bands_are_the_environments_illumination_transitions(run, data):
    _, _, _, _, env = run
    bands = mg.eclipse_bands(data, env)
    assert [b.kind for b in bands] == [mg.PENUMBRA, mg.UMBRA]
    pen, umb = bands
    assert pen.t_end == umb.t_start and umb.t_end == data.truth[0][-1]
    # on a 1 ms grid, each time is in the band of its own illumination class
    t = np.arange(0.0, DURATION, 1e-3)
    lit = env.illumination(t)
    first_shadow, first_umbra = t[np.argmax(lit < 1.0)], t[np.argmax(lit <= 0.0)]
    assert abs(pen.t_start - first_shadow) <= 1e-3 and abs(umb.t_start - first_umbra) <= 1e-3
    near = np.minimum(np.abs(t - pen.t_start), np.abs(t - umb.t_start)) < 1e-5
    in_pen = (t >= pen.t_start) & (t < pen.t_end)
    in_umb = t >= umb.t_start
    assert np.array_equal(((lit > 0.0) & (lit < 1.0))[~near], in_pen[~near])
    assert np.array_equal((lit <= 0.0)[~near], in_umb[~near])
    assert 5.0 < pen.t_end - pen.t_start < 15.0  # a LEO penumbra lasts seconds


def test_the_dipoles_are_the_applied_clipped_ones(data):
    names, t, dip, net = mg.dipole_series(data)
    assert names == list(MTQ_AXES) and len(t) == int(DURATION * 10) + 1
    # a stamp carries the step that ended there: a command acts from the next step on
    expect_x = np.where(t > 0.0, 0.1, 0.0)
    expect_y = np.where(t > 15.0 + 1e-9, -0.2, 0.0)  # -0.3 clipped to max_dipole 0.2
    assert np.array_equal(dip[:, 0], expect_x) and np.array_equal(dip[:, 1], expect_y)
    assert np.allclose(net, np.hypot(expect_x, expect_y), rtol=1e-15, atol=0.0)


def test_the_wheel_momentum_series_against_the_unloading(run, data):
    _, bag, _, config, _ = run
    r = plot.load_bag(str(bag))
    from sdf_rotation_ros.figures.devices import load_devices

    dev = load_devices(str(bag), [r.t0_ns + round(t * 1e9) for t in r.t_s], r.q_NB,
                       r.omega_B, config)
    names, _, speed, _ = dev.wheels
    m = mg.momentum_series(dev.wheels, data)
    j = np.array([WHEEL_J[n] for n in names])
    axes = np.array([WHEEL_AXES[n] for n in names])
    assert np.allclose(m.h_each, speed * j, rtol=1e-15, atol=0.0)
    h_B = (speed * j) @ axes
    assert np.allclose(m.h_norm, np.linalg.norm(h_B, axis=1), rtol=1e-12, atol=0.0)
    assert m.h_norm[-1] > 1e-3  # the motors spun them up
    _, t_m, _, net = mg.dipole_series(data)
    assert np.array_equal(m.dipole_t_s, t_m) and np.array_equal(m.dipole_norm, net)


def _tiny_bag(path: Path, field: tuple, dipole: tuple) -> Path:
    with BagWriter(path) as w:
        mag = w.add_topic("/mag", cdr.MAGNETIC_FIELD)
        mtq = w.add_topic("/magnetorquers/state", cdr.JOINT_STATE)
        pack_b = cdr.MagneticFieldPacker("mag", [[0.0] * 3] * 3).pack
        pack_m = cdr.EffortPacker(["mtq_x"]).pack
        for k in range(4):
            ns = k * 100_000_000
            w.write_pose("/pose", ns, "inertial", (0.0, 0.0, 0.0, 1.0))
            w.write_twist("/twist", ns, "body", (0.0, 0.0, 0.0))
            w.write_raw(mag, ns, pack_b(ns, field if k == 2 else (1e-5, 0.0, 0.0)))
            w.write_raw(mtq, ns, pack_m(ns, dipole if k == 3 else (0.1,)))
    return path


@pytest.mark.parametrize("field, dipole, words", [
    ((math.nan, 0.0, 0.0), (0.1,), "/mag message 2 (t = 0.2 s): a non-finite magnetic field"),
    ((1e-5, 0.0, 2.0), (0.1,), "/mag message 2 (t = 0.2 s): magnetic field beyond ±1 T"),
    ((1e-5, 0.0, 0.0), (math.inf,), "/magnetorquers/state message 3 (t = 0.3 s): a "
     "non-finite dipole"),
])
def test_a_magnetics_message_that_cannot_be_drawn_is_one_line_and_no_figure(
        tmp_path, capsys, field, dipole, words):
    bag = _tiny_bag(tmp_path / "bag", field, dipole)
    out = tmp_path / "figs"
    assert plot.main([str(bag), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {bag}: "), err
    assert words in err, err
    assert not (out.exists() and list(out.glob("*.png")))


def test_the_tiny_bag_unedited_draws_its_dipoles(tmp_path, capsys):
    bag = _tiny_bag(tmp_path / "bag", (1e-5, 0.0, 0.0), (0.1,))
    out = tmp_path / "figs"
    assert plot.main([str(bag), "--output", str(out)]) == 0, capsys.readouterr().err
    assert (out / "bag_magnetorquers.png").exists()
    assert not (out / "bag_magnetometer_mag.png").exists()  # no params: no truth


def test_a_bad_grid_start_is_one_line(tmp_path, capsys):
    bag = _tiny_bag(tmp_path / "bag", (1e-5, 0.0, 0.0), (0.1,))
    assert plot.main([str(bag), "--grid-start", "nan", "--output", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--grid-start" in err, err


def test_a_torquer_the_params_file_lacks_is_one_line_before_any_figure(tmp_path, capsys):
    bag = _tiny_bag(tmp_path / "bag", (1e-5, 0.0, 0.0), (0.1,))
    params = _write_params(tmp_path / "p.yaml", {
        "orbit.radius": 6_878_137.0, "magnetic_field.model": "dipole",
        "magnetorquer_names": ["mtq_a"], "magnetorquers.mtq_a.axis": [1.0, 0.0, 0.0],
        "magnetorquers.mtq_a.max_dipole": 0.2})
    out = tmp_path / "figs"
    assert plot.main([str(bag), "--params-file", str(params), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == (f"error: {bag}: /magnetorquers/state: magnetorquer 'mtq_x' is not in "
                   "the parameter file (mtq_a)\n"), err
    assert not (out.exists() and list(out.glob("*.png")))  # not even the attitude figure


ISS = ("1 25544U 98067A   21020.53488036  .00016717  00000-0  10270-3 0  9054",
       "2 25544  51.6423 353.0312 0000493 320.8755  39.2360 15.49309423 25703")


def test_a_tle_run_has_its_truth_on_the_tle_orbit(tmp_path, capsys):
    """The truth follows the configured orbit whatever its kind: an ISS TLE here."""
    values = {k: v for k, v in PARAMS.items() if not k.startswith(("orbit.", "wheel"))}
    values.update({"orbit.tle": list(ISS), "epoch": "2021-01-20T13:00:00Z",
                   "magnetic_field.model": "igrf"})
    params = _write_params(tmp_path / "p.yaml", values)
    (tmp_path / "s.yaml").write_text("- {t: 0.0, magnetorquers: {mtq_x: 0.1}}\n")
    bag = tmp_path / "bag"
    assert propagate.main(["--params-file", str(params), "--commands", str(tmp_path / "s.yaml"),
                           "--duration", "4", "--output", str(bag), "--quiet"]) == 0
    out = tmp_path / "figs"
    assert plot.main([str(bag), "--params-file", str(params), "--output", str(out)]) == 0, \
        capsys.readouterr().err
    assert (out / "bag_magnetic_field.png").exists()
    config = build_config(load_params_file(str(params)))
    env = build_environment(config)
    r = plot.load_bag(str(bag))
    d = mg.load_magnetics(str(bag), [r.t0_ns + round(t * 1e9) for t in r.t_s], r.q_NB, config)
    s = mg.magnetometer_series(d, env, "mag")
    b_S = _r_SB(PARAMS["magnetometers.mag.orientation"]).apply(
        _r_BN(_truth_q(d, s.t_s)).apply(env.b_N(s.t_s)))
    assert np.max(np.abs(s.measured_S - b_S)) < 1e-12 * np.max(np.abs(b_S))
    f = mg.field_along_orbit(d, env)
    assert f.period_s == pytest.approx(2.0 * math.pi / (15.49309423 * 2.0 * math.pi / 86400.0),
                                       rel=1e-3)


def test_the_attitude_between_poses_is_interpolated_and_exact_on_them():
    """A spin about z at 0.3 rad/s, poses every 0.1 s: on a pose stamp its own q, between
    two the rotation at that time to the nlerp error ((0.03 rad)^3 / 32 ~ 1e-6 rad), held
    beyond the ends."""
    t = np.arange(6) * 0.1
    q = np.array([[math.cos(0.15 * x), 0.0, 0.0, math.sin(0.15 * x)] for x in t])
    q[3] *= -1.0  # a publisher may flip the sign: the same attitude
    assert np.array_equal(mg.attitude_at((t, q), t), q)
    mid = mg.attitude_at((t, q), np.array([0.05, 0.27, 0.33, -1.0, 9.0]))
    angle = 2.0 * np.arctan2(mid[:, 3], mid[:, 0])
    angle = np.where(angle < -1e-9, angle + 2.0 * math.pi, angle)
    want = np.array([0.015, 0.081, 0.099, 0.0, 0.15])
    assert np.max(np.abs(np.mod(angle - want + math.pi, 2 * math.pi) - math.pi)) < 1e-5
    assert np.allclose(np.linalg.norm(mid, axis=1), 1.0, rtol=1e-15)
