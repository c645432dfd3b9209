"""One small publisher per device kind: a new sensor is a new class here, not edits across
the node. :class:`~.outputs.DeviceOutputs` builds them from the configuration and hands
each reading to the publisher of its device's name (names are unique among devices).

Each sensor publishes on a topic named after it, ``header.frame_id`` = the name of its
frame, QoS ``STATE_QOS`` (as every state topic), one reused message per publisher:

- IMU (``sensor_msgs/Imu``): rate [rad/s] and specific force [m/s²], mount axes;
- star tracker (``geometry_msgs/PoseWithCovarianceStamped``): attitude body → inertial,
  frame ``inertial_frame_id``; nothing when invalid (the buses carry the valid flag);
- magnetometer (``sensor_msgs/MagneticField``): the field [T], sensor axes, the spec's
  covariance [T²];
- coarse sun sensor (``sensor_msgs/Illuminance``): ``illuminance`` = the normalised
  output (a photocell's current relative to normal incidence in full Sun, the unit of its
  ``scale``: an illuminance-like scalar), ``variance`` = ``noise²``;
- fine sun sensor (``geometry_msgs/Vector3Stamped``): the measured unit Sun vector, sensor
  axes; nothing when invalid (Sun outside the field of view or in umbra, like the star
  tracker);
- magnetorquers (``magnetorquers/state``, ``sensor_msgs/JointState``): ``name`` =
  ``magnetorquer_names``, ``effort`` = the applied (clipped) dipole [A m²], with every
  publication (:class:`MagnetorquerStatePublisher`).

:func:`static_frames` gives ``/tf_static``'s body → device transforms: each IMU
(``q_BM``, ``r_B``), star tracker, magnetometer and sun sensor (``q_BS``), each wheel and
magnetorquer (``q_BW`` of its axis: the frame's +z is the wheel's spin axis, the torquer's
dipole axis).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

from geometry_msgs.msg import PoseWithCovarianceStamped, TransformStamped, Vector3Stamped
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import QoSProfile
from sensor_msgs.msg import Illuminance, Imu, JointState, MagneticField

from ..models.reaction_wheels import q_BW
from . import messages

if TYPE_CHECKING:
    from ..config import SimConfig
    from ..simulator import Sample

MAGNETORQUER_STATE_TOPIC = "magnetorquers/state"


class MakePublisher(Protocol):
    def __call__(self, node: Node, msg_type: type, topic: str, qos: QoSProfile | int
                 ) -> Publisher: ...


class ReadingPublisher(Protocol):
    """Publishes one device's readings (``reading.name`` = the device)."""

    def publish(self, reading: Any) -> None: ...


class _Publisher:
    def __init__(self, make: MakePublisher, node: Node, qos: QoSProfile, msg_type: type,
                 topic: str, msg: Any) -> None:
        self._pub = make(node, msg_type, topic, qos)
        self.msg = msg


class ImuPublisher(_Publisher):
    """``<imu>`` (sensor_msgs/Imu): no orientation, diagonal covariances; a channel that is
    off (a fault) has element 0 of its covariance -1 and zeros."""

    def __init__(self, make: MakePublisher, node: Node, qos: QoSProfile, spec: Any) -> None:
        self._variances = (spec.rate_covariance()[0][0], spec.accel_covariance()[0][0])
        super().__init__(make, node, qos, Imu, spec.name, messages.make_imu(
            spec.name, *self._variances))

    def publish(self, r: Any) -> None:
        messages.fill_imu(self.msg, r.stamp_ns, r.rate_M, r.accel_M)
        # a channel off (a fault): covariance element 0 = -1, "no data"
        messages.set_imu_channels(self.msg, r.gyro_valid, r.accel_valid, *self._variances)
        self._pub.publish(self.msg)


class StarTrackerPublisher(_Publisher):
    """``<tracker>`` (PoseWithCovarianceStamped in ``inertial_frame_id``); valid only."""

    def __init__(self, make: MakePublisher, node: Node, qos: QoSProfile, spec: Any,
                 inertial_frame_id: str) -> None:
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = inertial_frame_id
        super().__init__(make, node, qos, PoseWithCovarianceStamped, spec.name, msg)

    def publish(self, r: Any) -> None:
        if not r.valid:  # kept for the buses; ROS has no invalid pose
            return
        messages.fill_attitude_with_covariance(self.msg, r.stamp_ns, r.q_NB, r.covariance_N)
        self._pub.publish(self.msg)


class MagnetometerPublisher(_Publisher):
    """``<magnetometer>`` (sensor_msgs/MagneticField) [T], sensor axes."""

    def __init__(self, make: MakePublisher, node: Node, qos: QoSProfile, spec: Any) -> None:
        super().__init__(make, node, qos, MagneticField, spec.name,
                         messages.make_magnetic_field(spec.name, spec.covariance()))

    def publish(self, r: Any) -> None:
        messages.fill_magnetic_field(self.msg, r.stamp_ns, r.b_S)
        self._pub.publish(self.msg)


class CoarseSunSensorPublisher(_Publisher):
    """``<coarse sun sensor>`` (sensor_msgs/Illuminance): the normalised output."""

    def __init__(self, make: MakePublisher, node: Node, qos: QoSProfile, spec: Any) -> None:
        super().__init__(make, node, qos, Illuminance, spec.name,
                         messages.make_illuminance(spec.name, spec.noise ** 2))

    def publish(self, r: Any) -> None:
        messages.fill_illuminance(self.msg, r.stamp_ns, r.output)
        self._pub.publish(self.msg)


class FineSunSensorPublisher(_Publisher):
    """``<fine sun sensor>`` (geometry_msgs/Vector3Stamped): unit vector; valid only."""

    def __init__(self, make: MakePublisher, node: Node, qos: QoSProfile, spec: Any) -> None:
        super().__init__(make, node, qos, Vector3Stamped, spec.name,
                         messages.make_vector3_stamped(spec.name))

    def publish(self, r: Any) -> None:
        if not r.valid:  # kept for the buses (their valid flag); counted by the Simulator
            return
        messages.fill_vector3_stamped(self.msg, r.stamp_ns, r.vector_S)
        self._pub.publish(self.msg)


def reading_publishers(make: MakePublisher, node: Node, qos: QoSProfile, config: SimConfig
                       ) -> dict[str, ReadingPublisher]:
    """``{device name: its publisher}`` for every sensor of ``config``."""
    cfg = config
    out: dict[str, ReadingPublisher] = {}
    for spec in cfg.imus:
        out[spec.name] = ImuPublisher(make, node, qos, spec)
    for spec in cfg.star_trackers:
        out[spec.name] = StarTrackerPublisher(make, node, qos, spec, cfg.inertial_frame_id)
    for spec in cfg.magnetometers:
        out[spec.name] = MagnetometerPublisher(make, node, qos, spec)
    for spec in cfg.sun_sensors:
        kind = CoarseSunSensorPublisher if spec.type == "coarse" else FineSunSensorPublisher
        out[spec.name] = kind(make, node, qos, spec)
    return out


class MagnetorquerStatePublisher(_Publisher):
    """``magnetorquers/state`` (JointState): effort = applied dipole [A m²] per torquer."""

    def __init__(self, make: MakePublisher, node: Node, qos: QoSProfile, config: SimConfig
                 ) -> None:
        msg = JointState()
        msg.name = [m.name for m in config.magnetorquers]
        super().__init__(make, node, qos, JointState, MAGNETORQUER_STATE_TOPIC, msg)

    def emit(self, s: Sample) -> None:
        m = getattr(s, "magnetorquers", None)
        if m is None:
            return
        messages.fill_joint_efforts(self.msg, s.stamp_ns, m.dipole_Am2)
        self._pub.publish(self.msg)


def static_frames(config: SimConfig) -> list[TransformStamped]:
    """``/tf_static``: body → each device frame (stamp 0: valid at all times)."""
    cfg = config
    body = cfg.body_frame_id
    out = [messages.make_transform(body, s.name, 0, s.q_BM, s.r_B) for s in cfg.imus]
    out += [messages.make_transform(body, s.name, 0, s.q_BS) for s in cfg.star_trackers]
    out += [messages.make_transform(body, w.name, 0, q_BW(w.unit_axis_B)) for w in cfg.wheels]
    out += [messages.make_transform(body, s.name, 0, s.q_BS)
            for s in (*cfg.magnetometers, *cfg.sun_sensors)]
    out += [messages.make_transform(body, m.name, 0, q_BW(m.unit_axis_B))
            for m in cfg.magnetorquers]
    return out
