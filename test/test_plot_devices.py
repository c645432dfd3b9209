"""``plot`` of a bag with devices: the Allan deviation against allantools (an independent
implementation), the star-tracker residual against known rotations, and the figures of a
``propagate`` run of ``config/microsat.yaml`` with wheel commands, whose gyro error and
tracker residual statistics are the configured noise."""

from __future__ import annotations

import math
from pathlib import Path

import allantools
import numpy as np
import pytest
import yaml

from sdf_rotation_ros.config import build_config, load_params_file
from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.figures.devices import (
    ARCSEC,
    allan_deviation,
    load_devices,
    residual_B,
)
from sdf_rotation_ros.tools import plot, propagate

REPO = Path(__file__).resolve().parents[1]
MICROSAT = REPO / "config" / "microsat.yaml"


def test_allan_deviation_equals_allantools_overlapping_adev():
    rng = np.random.default_rng(7)
    dt = 0.005
    y = 1e-4 * rng.standard_normal(20_000) + np.cumsum(1e-7 * rng.standard_normal(20_000))
    taus = [1, 2, 5, 10, 50, 200, 1000, 4000]
    tau, ours = allan_deviation(y, dt, taus)
    ref_tau, ref, _, _ = allantools.oadev(y, rate=1 / dt, data_type="freq",
                                          taus=[m * dt for m in taus])
    assert np.allclose(tau, ref_tau, rtol=1e-12)
    assert np.allclose(ours, ref, rtol=1e-9, atol=0)


def test_white_rate_noise_reads_its_density_at_one_second():
    rng = np.random.default_rng(3)
    dt, arw = 0.01, 2e-5  # rad/√s
    y = arw / math.sqrt(dt) * rng.standard_normal(200_000)
    tau, adev = allan_deviation(y, dt, [100])
    assert tau[0] == pytest.approx(1.0) and adev[0] == pytest.approx(arw, rel=0.03)


@pytest.mark.parametrize("axis", [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0.6, -0.8, 0.0)])
def test_the_residual_is_the_small_rotation_in_body_axes(axis):
    q_true = quat.normalize((0.3, -0.5, 0.7, 0.2))
    angle = 20 * ARCSEC
    q_meas = quat.multiply(q_true, quat.from_axis_angle(axis, angle))  # body-axes error
    res = residual_B(np.array([q_true]), np.array([q_meas]))[0]
    assert np.allclose(res, np.array(axis) * angle, rtol=1e-6, atol=1e-15)
    flipped = residual_B(np.array([q_true]), -np.array([q_meas]))[0]  # q and −q alike
    assert np.allclose(flipped, res, rtol=1e-12, atol=0)


@pytest.fixture(scope="module")
def microsat_bag(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("plotdev")
    sched = tmp / "commands.yaml"
    sched.write_text(yaml.safe_dump([{"t": 1.0, "wheels": {"rw_a": 0.001, "rw_b": -0.001}}]))
    bag = tmp / "bag"
    assert propagate.main(["--params-file", str(MICROSAT), "--commands", str(sched),
                           "--duration", "20", "--output", str(bag), "--quiet"]) == 0
    return tmp, bag


def test_device_figures_of_a_propagated_microsat(microsat_bag, capsys):
    tmp, bag = microsat_bag
    out = tmp / "figures"
    out.mkdir()
    assert plot.main([str(bag), "--output", str(out), "--params-file", str(MICROSAT)]) == 0
    written = {Path(p).name for p in capsys.readouterr().out.split()}
    for kind in ("gyro_imu", "allan_imu", "star_tracker_star_tracker", "wheels", "attitude"):
        assert f"bag_{kind}.png" in written, written
        assert (out / f"bag_{kind}.png").stat().st_size > 10_000


def test_the_loaded_device_data_carry_the_configured_noise(microsat_bag):
    _, bag = microsat_bag
    cfg = build_config(load_params_file(str(MICROSAT)))
    run = plot.load_bag(str(bag))
    stamps = [run.t0_ns + round(t * 1e9) for t in run.t_s]
    data = load_devices(str(bag), stamps, run.q_NB, run.omega_B, cfg)
    # star tracker: the residual's spread about the sensor axes is the configured noise
    (tracker,) = cfg.star_trackers
    t, q_meas = data.trackers[tracker.name]
    assert len(t) >= 190  # 10 Hz over 20 s
    t_true, q_true, w_true = data.truth
    idx = np.searchsorted(np.round(t_true * 1e9), np.round(t * 1e9))
    res_B = residual_B(q_true[idx], q_meas)
    r_bs = np.array(quat.to_rotation_matrix(tracker.q_BS))
    res_S = res_B @ r_bs  # body → sensor axes
    sd = res_S.std(axis=0)
    assert sd[0] == pytest.approx(tracker.cross_boresight_noise, rel=0.25)
    assert sd[2] == pytest.approx(tracker.about_boresight_noise, rel=0.25)
    # gyro: its error against the truth is the white noise of the configured density
    (imu,) = cfg.imus
    t, rate_M, _ = data.imus[imu.name]
    assert len(t) == pytest.approx(20 * imu.rate, abs=2)
    idx = np.searchsorted(np.round(t_true * 1e9), np.round(t * 1e9))
    hit = np.round(t_true[np.minimum(idx, len(t_true) - 1)] * 1e9) == np.round(t * 1e9)
    err = rate_M[hit] @ np.array(quat.to_rotation_matrix(imu.q_BM)).T - w_true[idx[hit]]
    white = imu.gyro.white / math.sqrt(1.0 / imu.rate)
    assert err.std(axis=0) == pytest.approx([white] * 3, rel=0.3)
    # wheels: the commanded pair spins up in opposite senses
    names, _, speed, torque = data.wheels
    assert names == list(cfg.wheel_names)
    assert speed[-1, 0] > 0.0 > speed[-1, 1] and torque[-1, 0] == 0.001


# ------------------------------------------ device topics that cannot be drawn (issue 19)

T0 = 1_700_000_000_000_000_000
N_STATES = 6


def _stamp(msg, ns: int):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
    return msg


def write_device_bag(path: Path, edit=None) -> Path:
    """A bag of a spin about z (pose/twist every 0.1 s) with an IMU ``/imu``, a star
    tracker ``/st`` and ``/wheels/state`` (2 wheels) at the same stamps; ``edit(topic, k,
    msg)`` may change the k-th message of a device topic before it is written."""
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from sensor_msgs.msg import Imu, JointState

    from sdf_rotation_ros.bags import BagWriter

    with BagWriter(path) as w:
        w.add_topic("/imu", "sensor_msgs/msg/Imu")
        w.add_topic("/st", "geometry_msgs/msg/PoseWithCovarianceStamped")
        w.add_topic("/wheels/state", "sensor_msgs/msg/JointState")
        for k in range(N_STATES):
            ns = T0 + k * 100_000_000
            q = quat.from_axis_angle((0, 0, 1), 0.03 * k)
            w.write_pose("/pose", ns, "inertial", (q[1], q[2], q[3], q[0]))
            w.write_twist("/twist", ns, "body", (0.0, 0.0, 0.3))
            imu = _stamp(Imu(), ns)
            imu.angular_velocity.z = 0.3
            imu.linear_acceleration.x = 0.01
            st = _stamp(PoseWithCovarianceStamped(), ns)
            o = st.pose.pose.orientation
            o.w, o.x, o.y, o.z = q
            wheels = _stamp(JointState(name=["rw_a", "rw_b"], velocity=[10.0 + k, -10.0],
                                       effort=[0.001, 0.0]), ns)
            for topic, msg in (("/imu", imu), ("/st", st), ("/wheels/state", wheels)):
                if edit is not None:
                    edit(topic, k, msg)
                w.write(topic, ns, msg)
    return path


def _on(topic: str, index: int, change):
    def edit(t, k, msg):
        if t == topic and k == index:
            change(msg)
    return edit


def _set(obj, **fields):
    for name, value in fields.items():
        setattr(obj, name, value)


BAD_DEVICE_MESSAGES = [  # (topic, index, change, words)
    ("/wheels/state", 2, lambda m: _set(m, name=["rw_a", "rw_b", "rw_c", "rw_d"]),
     "4 names but 2 velocities"),
    ("/wheels/state", 3, lambda m: _set(m, name=["rw_b", "rw_a"]),
     "the wheel names changed from [rw_a, rw_b] to [rw_b, rw_a]"),
    ("/wheels/state", 1, lambda m: _set(m, name=["rw_a"], velocity=[1.0], effort=[0.0]),
     "the wheel names changed"),
    ("/wheels/state", 4, lambda m: _set(m, velocity=[math.nan, 1.0]), "non-finite wheel"),
    ("/wheels/state", 0, lambda m: _set(m, effort=[0.001]), "2 names but 2 velocities and "
     "1 efforts"),
    ("/imu", 2, lambda m: _set(m.angular_velocity, y=math.nan), "non-finite angular"),
    ("/imu", 5, lambda m: _set(m.angular_velocity, x=-math.inf), "non-finite angular"),
    ("/imu", 1, lambda m: _set(m.linear_acceleration, z=math.inf), "linear acceleration"),
    ("/imu", 3, lambda m: _set(m.angular_velocity, z=1e300), "beyond ±1e+06 rad/s"),
    ("/st", 2, lambda m: _set(m.pose.pose.orientation, w=0.0, x=0.0, y=0.0, z=0.0),
     "a zero quaternion"),
    ("/st", 4, lambda m: _set(m.pose.pose.orientation, x=math.nan), "non-finite quaternion"),
    ("/st", 1, lambda m: _set(m.pose.pose.orientation, w=1e-200, x=0.0, y=0.0, z=0.0),
     "norm 1e-200"),
]


@pytest.mark.parametrize("topic, index, change, words", BAD_DEVICE_MESSAGES)
def test_a_device_message_that_cannot_be_drawn_is_one_line_and_no_figure(
        tmp_path, capsys, topic, index, change, words):
    bag = write_device_bag(tmp_path / "bag", _on(topic, index, change))
    out = tmp_path / "figs"
    assert plot.main([str(bag), "--output", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"error: {bag}: {topic} message {index} (t = {index * 0.1:g} s): "), err
    assert words in err, err
    assert not list(out.glob("*.png")) if out.exists() else True  # nothing left behind


def test_the_same_device_bag_unedited_is_drawn(tmp_path, capsys):
    bag = write_device_bag(tmp_path / "bag")
    out = tmp_path / "figs"
    assert plot.main([str(bag), "--output", str(out)]) == 0, capsys.readouterr().err
    assert sorted(p.name for p in out.glob("*.png")) == [
        "bag_attitude.png", "bag_gyro_imu.png", "bag_rates.png", "bag_star_tracker_st.png",
        "bag_wheels.png"]
    run = plot.load_bag(str(bag))
    data = load_devices(str(bag), [run.t0_ns + round(t * 1e9) for t in run.t_s], run.q_NB,
                        run.omega_B)
    names, t, speed, _torque = data.wheels
    assert names == ["rw_a", "rw_b"] and np.allclose(t, 0.1 * np.arange(N_STATES))
    assert speed[:, 0].tolist() == [10.0 + k for k in range(N_STATES)]
    # the tracker measured the truth exactly: no residual
    _, q_st = data.trackers["st"]
    assert np.allclose(residual_B(run.q_NB, q_st), 0.0, atol=1e-15)
