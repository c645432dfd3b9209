"""The last-line guard (issue 19): a sample or sensor reading holding a NaN or an infinity
is never published, on ROS or on a bus; it is dropped and counted in the diagnostics
(``dropped_non_finite_samples``, ``dropped_non_finite_readings``). Before, a non-finite Imu
was published with status OK. Exercised through :class:`OutputSink` with recording
publishers (messages are built as the node builds them; no ROS graph is needed)."""

from __future__ import annotations

import math

from sdf_rotation_ros.config import build_config, default_values
from sdf_rotation_ros.core.clocked import Sample, WheelsSample
from sdf_rotation_ros.core.wrench import Wrench
from sdf_rotation_ros.models.devices import ImuReading, StarTrackerReading
from sdf_rotation_ros.ros.outputs import OutputSink, finite_outputs

from output_fakes import Buses, Node, Sim

NAN, INF = math.nan, math.inf
Z3 = (0.0, 0.0, 0.0)
COV = ((1e-10, 0.0, 0.0), (0.0, 1e-10, 0.0), (0.0, 0.0, 1e-10))


def sample(t: int, q=(1.0, 0.0, 0.0, 0.0), w=Z3, wheels=None) -> Sample:
    return Sample(t, q, w, Wrench(Z3, Z3), wheels)


def config():
    v = default_values()
    v.update({"imu_names": ["imu"], "imus.imu.rate": 100.0, "star_tracker_names": ["st"],
              "star_trackers.st.rate": 10.0, "wheel_names": ["rw"],
              "wheels.rw.axis": [0.0, 0.0, 1.0], "wheels.rw.spin_inertia": 0.01})
    return build_config(v)


def test_non_finite_readings_and_samples_are_dropped_counted_and_never_published():
    good_imu = ImuReading("imu", 10, (0.1, 0.2, 0.3), (0.0, 0.0, 9.8))
    bad = [ImuReading("imu", 20, (0.1, NAN, 0.3), (0.0, 0.0, 9.8)),
           ImuReading("imu", 30, (0.1, 0.2, 0.3), (-INF, INF, 0.0)),
           StarTrackerReading("st", 40, (NAN, 0.0, 0.0, 0.0), COV),
           StarTrackerReading("st", 50, (1.0, 0.0, 0.0, 0.0), ((INF, 0, 0), (0, 0, 0), Z3))]
    good_st = StarTrackerReading("st", 60, (1.0, 0.0, 0.0, 0.0), COV)
    wheels_ok = WheelsSample((0.0,), (1.0,), (0.0,))
    samples = [sample(10, wheels=wheels_ok), sample(20, w=(NAN, 0.0, 0.0), wheels=wheels_ok),
               sample(30, wheels=WheelsSample((0.0,), (INF,), (0.0,))),
               sample(40, wheels=wheels_ok)]
    node, buses = Node(), Buses()
    warned: list = []
    sink = OutputSink(node, Sim([good_imu, *bad, good_st]), config(),
                      lambda key, text: warned.append((key, text)), buses)
    node.sent.clear()  # /tf_static at construction
    sink.emit(samples)
    assert sink.snapshot() == {"dropped_non_finite_samples": 2,
                               "dropped_non_finite_readings": 4}
    assert [k for k, _ in warned] == ["non_finite"]
    published = {}
    for topic, msg in node.sent:
        published.setdefault(topic, []).append(msg)
    assert len(published["pose"]) == len(published["twist"]) == 2  # stamps 10 and 40
    assert len(published["imu"]) == 1 and len(published["st"]) == 1
    for msg in published["imu"]:
        v = msg.angular_velocity
        assert all(math.isfinite(x) for x in (v.x, v.y, v.z))
    (b_samples, b_readings), = buses.got
    assert [s.stamp_ns for s in b_samples] == [10, 40]
    assert b_readings == [good_imu, good_st]
    sink.emit([sample(50)])  # nothing new: the counters stay, no new warning
    assert sink.snapshot()["dropped_non_finite_readings"] == 4 and len(warned) == 1


def test_finite_outputs_keeps_every_finite_one_in_order():
    rs = [ImuReading("imu", t, (1e308, -1e308, 5e-324), (0.0, 0.0, 0.0)) for t in range(3)]
    ss = [sample(t, q=(0.5, 0.5, 0.5, 0.5)) for t in range(3)]
    assert finite_outputs(ss, rs) == (ss, rs, 0, 0)
