"""Every conversion between ROS messages and the simulation's numbers, in one place.

Used by the node, the monitor, the tools and the tests. ROS messages order quaternions
**x, y, z, w**; the core is scalar first (**w, x, y, z**): the functions here say which
they take and give. Times: ROS ``builtin_interfaces/Time`` ↔ integer nanoseconds.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import (
    PoseStamped,
    PoseWithCovarianceStamped,
    TransformStamped,
    TwistStamped,
    Vector3Stamped,
    WrenchStamped,
)
from sensor_msgs.msg import Illuminance, Imu, JointState, MagneticField

from ..core import quaternion as quat

NS_PER_S = 1_000_000_000
# builtin_interfaces/Time holds int32 sec: what a stamp can say, in ns. rclpy does not
# check the range when a field is set; the C conversion wraps it (2**31 s became -2**31).
MIN_STAMP_NS = -(2**31) * NS_PER_S
MAX_STAMP_NS = (2**31 - 1) * NS_PER_S + NS_PER_S - 1


def stamp_to_ns(stamp: Time) -> int:
    """``builtin_interfaces/Time`` → integer ns."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def time_error(stamp: Time) -> str | None:
    """Why ``stamp`` is no time to run a clock on (None if it is one): a negative time
    (rclpy's Time refuses it) or ``nanosec`` of 1e9 or more (not normalised)."""
    if stamp.sec < 0:
        return f"negative time (sec = {stamp.sec})"
    if not 0 <= stamp.nanosec < NS_PER_S:
        return f"nanosec = {stamp.nanosec} is not below 1e9"
    return None


def set_stamp(stamp: Time, t_ns: int) -> None:
    """Write integer ns ``t_ns`` into a ``builtin_interfaces/Time`` in place; ValueError if
    it does not fit (int32 seconds): a stamp never wraps."""
    t_ns = int(t_ns)
    if not MIN_STAMP_NS <= t_ns <= MAX_STAMP_NS:
        raise ValueError(f"time {t_ns} ns does not fit builtin_interfaces/Time (int32 seconds)")
    stamp.sec, stamp.nanosec = divmod(t_ns, NS_PER_S)


def ns_to_stamp(t_ns: int) -> Time:
    """Integer ns → a new ``builtin_interfaces/Time``; ValueError if it does not fit."""
    stamp = Time()
    set_stamp(stamp, t_ns)
    return stamp


def fill_pose(msg: PoseStamped, t_ns: int, q_NB: quat.Quat) -> None:
    """``msg`` ← stamp and attitude ``q_NB`` (given **w, x, y, z**; written x, y, z, w)."""
    set_stamp(msg.header.stamp, t_ns)
    o = msg.pose.orientation
    o.w, o.x, o.y, o.z = q_NB


def fill_twist(msg: TwistStamped, t_ns: int, omega_B: Sequence[float]) -> None:
    """``msg`` ← stamp and ``twist.angular`` = ``omega_B`` [rad/s, body frame]."""
    set_stamp(msg.header.stamp, t_ns)
    a = msg.twist.angular
    a.x, a.y, a.z = omega_B


def fill_wrench(msg: WrenchStamped, t_ns: int, force: Sequence[float],
                torque: Sequence[float]) -> None:
    """``msg`` ← stamp, ``force`` [N] and ``torque`` [N m]."""
    set_stamp(msg.header.stamp, t_ns)
    f, t = msg.wrench.force, msg.wrench.torque
    f.x, f.y, f.z = force
    t.x, t.y, t.z = torque


def make_wrench(t_ns: int, frame_id: str, force: Sequence[float] = (0.0, 0.0, 0.0),
                torque: Sequence[float] = (0.0, 0.0, 0.0)) -> WrenchStamped:
    """A new ``WrenchStamped`` in ``frame_id``."""
    msg = WrenchStamped()
    msg.header.frame_id = frame_id
    fill_wrench(msg, t_ns, force, torque)
    return msg


def pose_q_wxyz(msg: PoseStamped) -> quat.Quat:
    """The attitude of a pose, **w, x, y, z** (scalar first, as the core)."""
    o = msg.pose.orientation
    return (o.w, o.x, o.y, o.z)


def twist_omega(msg: TwistStamped) -> quat.Vec3:
    """``twist.angular`` as a 3-tuple [rad/s]."""
    a = msg.twist.angular
    return (a.x, a.y, a.z)


def wrench_vectors(msg: WrenchStamped) -> tuple[quat.Vec3, quat.Vec3]:
    """``(force, torque)`` of a ``WrenchStamped`` as 3-tuples, in its frame."""
    f, t = msg.wrench.force, msg.wrench.torque
    return (f.x, f.y, f.z), (t.x, t.y, t.z)


def _cdr_header_doubles(data: bytes, count: int) -> tuple[int, tuple[float, ...]]:
    """A serialized ``*Stamped`` message (CDR, as rmw takes it raw): its header stamp [ns]
    and the ``count`` doubles after the header's ``frame_id``."""
    order = "<" if data[1] & 1 else ">"  # encapsulation: CDR little / big endian
    sec, nanosec, length = struct.unpack_from(order + "iII", data, 4)
    start = (12 + length + 7) & ~7  # doubles align to 8 from the payload's start
    return sec * NS_PER_S + nanosec, struct.unpack_from(f"{order}{count}d", data, 4 + start)


def pose_from_cdr(data: bytes) -> tuple[int, quat.Quat]:
    """A serialized ``PoseStamped``: stamp [ns] and attitude **w, x, y, z** (what
    :func:`pose_q_wxyz` gives, without building the message: ~30x cheaper)."""
    stamp, v = _cdr_header_doubles(data, 7)
    return stamp, (v[6], v[3], v[4], v[5])


def twist_from_cdr(data: bytes) -> tuple[int, quat.Vec3]:
    """A serialized ``TwistStamped``: stamp [ns] and ``twist.angular`` [rad/s]."""
    stamp, v = _cdr_header_doubles(data, 6)
    return stamp, (v[3], v[4], v[5])


# -- devices ------------------------------------------------------------------------------
UNKNOWN_POSITION_VARIANCE = 1e12  # [m²]: a star tracker measures no position


def fill_imu(msg: Imu, t_ns: int, rate_M: Sequence[float], accel_M: Sequence[float]) -> None:
    """``msg`` ← stamp, angular velocity [rad/s] and linear acceleration [m/s²], both in
    the IMU's mount axes (``header.frame_id`` = the IMU's name, set once)."""
    set_stamp(msg.header.stamp, t_ns)
    a, b = msg.angular_velocity, msg.linear_acceleration
    a.x, a.y, a.z = rate_M
    b.x, b.y, b.z = accel_M


def set_imu_channels(msg: Imu, gyro_valid: bool, accel_valid: bool, rate_variance: float,
                     accel_variance: float) -> None:
    """``msg``'s covariance element 0 per channel: the variance, or -1 for a channel that is
    off (a fault; the sensor_msgs/Imu convention for "no data", its numbers then zero)."""
    msg.angular_velocity_covariance[0] = rate_variance if gyro_valid else -1.0
    msg.linear_acceleration_covariance[0] = accel_variance if accel_valid else -1.0


def make_imu(frame_id: str, rate_variance: float, accel_variance: float) -> Imu:
    """A ``sensor_msgs/Imu`` template: no orientation (``orientation_covariance[0] = -1``),
    diagonal rate [(rad/s)²] and acceleration [(m/s²)²] covariances per axis."""
    msg = Imu()
    msg.header.frame_id = frame_id
    msg.orientation_covariance[0] = -1.0
    for i in (0, 4, 8):
        msg.angular_velocity_covariance[i] = rate_variance
        msg.linear_acceleration_covariance[i] = accel_variance
    return msg


def fill_attitude_with_covariance(msg: PoseWithCovarianceStamped, t_ns: int, q_NB: quat.Quat,
                                  covariance_N: Sequence[Sequence[float]]) -> None:
    """``msg`` ← stamp, measured attitude ``q_NB`` (given **w, x, y, z**) and its rotation
    covariance [rad², about the header frame's axes]; position not measured (zero, with
    :data:`UNKNOWN_POSITION_VARIANCE`)."""
    set_stamp(msg.header.stamp, t_ns)
    o = msg.pose.pose.orientation
    o.w, o.x, o.y, o.z = q_NB
    c = msg.pose.covariance
    for i in range(3):
        c[7 * i] = UNKNOWN_POSITION_VARIANCE
        for j in range(3):
            c[6 * (3 + i) + 3 + j] = covariance_N[i][j]


def fill_joint_state(msg: JointState, t_ns: int, position: Sequence[float],
                     velocity: Sequence[float], effort: Sequence[float]) -> None:
    """``msg`` ← stamp and per-joint (``msg.name`` order) position, velocity and effort."""
    set_stamp(msg.header.stamp, t_ns)
    msg.position, msg.velocity, msg.effort = list(position), list(velocity), list(effort)


def fill_joint_efforts(msg: JointState, t_ns: int, effort: Sequence[float]) -> None:
    """``msg`` ← stamp and per-joint (``msg.name`` order) effort only; ``position`` and
    ``velocity`` stay empty (``magnetorquers/state``: effort = applied dipole [A m²])."""
    set_stamp(msg.header.stamp, t_ns)
    msg.effort = list(effort)


def joint_efforts(msg: JointState) -> tuple[list[str], list[float]]:
    """``(name[], effort[])`` of a JointState command, as lists (lengths unchecked)."""
    return list(msg.name), [float(e) for e in msg.effort]


def fill_transform(msg: TransformStamped, t_ns: int, q_PC: quat.Quat,
                   r_P: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
    """``msg`` ← stamp, the rotation child → parent ``q_PC`` (given **w, x, y, z**) and the
    child origin in the parent frame ``r_P`` [m]; frames set on the message."""
    set_stamp(msg.header.stamp, t_ns)
    r, t = msg.transform.rotation, msg.transform.translation
    r.w, r.x, r.y, r.z = q_PC
    t.x, t.y, t.z = r_P


def make_transform(parent: str, child: str, t_ns: int, q_PC: quat.Quat,
                   r_P: Sequence[float] = (0.0, 0.0, 0.0)) -> TransformStamped:
    """A new ``TransformStamped`` parent ← child."""
    msg = TransformStamped()
    msg.header.frame_id, msg.child_frame_id = parent, child
    fill_transform(msg, t_ns, q_PC, r_P)
    return msg


# -- magnetics and Sun (issue 22) ---------------------------------------------------------
def make_magnetic_field(frame_id: str, covariance: Sequence[Sequence[float]]) -> MagneticField:
    """A ``sensor_msgs/MagneticField`` template in ``frame_id`` (the magnetometer's sensor
    frame) with its 3×3 ``covariance`` [T², sensor axes], row-major."""
    msg = MagneticField()
    msg.header.frame_id = frame_id
    for i in range(3):
        for j in range(3):
            msg.magnetic_field_covariance[3 * i + j] = float(covariance[i][j])
    return msg


def fill_magnetic_field(msg: MagneticField, t_ns: int, b_S: Sequence[float]) -> None:
    """``msg`` ← stamp and the measured field ``b_S`` [T, sensor axes]."""
    set_stamp(msg.header.stamp, t_ns)
    f = msg.magnetic_field
    f.x, f.y, f.z = b_S


def magnetic_field(msg: MagneticField) -> quat.Vec3:
    """``magnetic_field`` as a 3-tuple [T, in the header's frame]."""
    f = msg.magnetic_field
    return (f.x, f.y, f.z)


def make_illuminance(frame_id: str, variance: float) -> Illuminance:
    """A ``sensor_msgs/Illuminance`` template for a coarse sun sensor: ``illuminance`` is
    its normalised output (the unit of its ``scale``), ``variance`` = ``noise²``."""
    msg = Illuminance()
    msg.header.frame_id = frame_id
    msg.variance = float(variance)
    return msg


def fill_illuminance(msg: Illuminance, t_ns: int, output: float) -> None:
    """``msg`` ← stamp and a coarse sun sensor's ``output``."""
    set_stamp(msg.header.stamp, t_ns)
    msg.illuminance = float(output)


def make_vector3_stamped(frame_id: str) -> Vector3Stamped:
    """A ``geometry_msgs/Vector3Stamped`` template in ``frame_id``."""
    msg = Vector3Stamped()
    msg.header.frame_id = frame_id
    return msg


def fill_vector3_stamped(msg: Vector3Stamped, t_ns: int, v: Sequence[float]) -> None:
    """``msg`` ← stamp and ``vector`` = ``v`` (a fine sun sensor's unit Sun vector, sensor
    axes)."""
    set_stamp(msg.header.stamp, t_ns)
    a = msg.vector
    a.x, a.y, a.z = v


def vector3(msg: Vector3Stamped) -> quat.Vec3:
    """``vector`` of a ``Vector3Stamped`` as a 3-tuple."""
    a = msg.vector
    return (a.x, a.y, a.z)


def seconds_text(t_ns: int) -> str:
    """``t_ns`` as seconds with 9 decimals, exactly (integer arithmetic)."""
    sign, a = ("-" if t_ns < 0 else ""), abs(int(t_ns))
    return f"{sign}{a // NS_PER_S}.{a % NS_PER_S:09d}"


def fault_value_text(value: Sequence[float]) -> str:
    """A fault's numbers as a list of Python reprs (``[5.0]``): reads back exactly."""
    return "[" + ", ".join(repr(float(v)) for v in value) + "]"


def make_faults(t_ns: int, active: Sequence[tuple[int, object]], hardware_id: str
                ) -> DiagnosticArray:
    """The ``faults`` topic's message: stamp ``t_ns`` (the time the change acts from), one
    WARN status per active fault in ``active`` ((time it acts from [ns], ``faults.Fault``)):
    name = the device, message = the mode, values ``mode``, ``value``, ``since_s``."""
    msg = DiagnosticArray()
    set_stamp(msg.header.stamp, t_ns)
    for since_ns, fault in active:
        msg.status.append(DiagnosticStatus(
            level=DiagnosticStatus.WARN, name=fault.device, message=fault.mode,
            hardware_id=hardware_id,
            values=[KeyValue(key="mode", value=fault.mode),
                    KeyValue(key="value", value=fault_value_text(fault.value)),
                    KeyValue(key="since_s", value=seconds_text(since_ns))]))
    return msg
