"""A closed-loop attitude controller for ``attitude_sim`` with ``config/microsat.yaml``.

It reads the gyro (``imu``) and the star tracker (``star_tracker``), estimates the
attitude, and commands the four reaction wheels (``wheels/command``) to slew the
microsatellite by 30° about a body axis from its initial attitude, then hold it
(inertially). Run it next to the node (either way of starting it)::

    scripts/run_sim.sh --params-file config/microsat.yaml       # or: ros2 run sdf_rotation_ros
        # attitude_sim --ros-args --params-file config/microsat.yaml
    .venv/bin/python examples/attitude_controller.py --truth    # ROS_DOMAIN_ID 42 unless set

With a ROS install (colcon, sourced) run it with ``python3`` instead of
``.venv/bin/python``; ``--stepped`` then starts the installed node.

It logs, every ``log_period`` seconds (a ROS parameter, default 10), the simulation time
since the simulator's start (the stamps minus the grid's start, the first ``net_wrench``,
which is transient local), its estimated pointing error and, with ``--truth``, the true
one from ``pose``. ``--duration S`` stops it S seconds after the slew began; on Ctrl-C or
then it prints the settling times and, with ``--plot FILE``, draws the true (``--plot``
implies ``--truth``) and estimated errors.

Or let it start a paused master node and step it itself, and plot the pointing error::

    .venv/bin/python examples/attitude_controller.py --stepped --duration 200 \\
        --plot sdf_figures/closed_loop_pointing.png

The controller, in three parts:

- **Estimate**: the latest star-tracker attitude, propagated with the gyro samples that
  came after it (body rates: microsat.yaml's IMU is mounted body-aligned; ``imu_mount``
  turns other mounts). A tracker sample is used from the first control instant *after*
  its stamp, so the command does not depend on whether the tracker or the IMU sample of
  the same instant arrived first.
- **Control** at ``control_rate``: a PD law on the quaternion error
  ``e = 2 vec(q_err)``, ``q_err = q_target* ⊗ q_est``, written as a rate command:
  ``omega_ref = -sat(kp/kd · e, max_rate)``, ``tau = -I · kd · (omega - omega_ref)``
  (``I (-kp e - kd omega)`` when the rate limit is not reached). ``max_rate`` bounds the
  slew rate and so the wheel momentum; the torque is scaled down (direction kept) so no
  wheel is asked for more than ``max_wheel_torque``.
- **Wheels**: a wheel's motor torque ``u_i`` acts on the body as ``-u_i a_i``, so the body
  torque ``tau`` needs ``u = -A⁺ tau`` (A: the wheel axes as columns; the pseudo-inverse
  gives the least-norm split over the four wheels).
"""

from __future__ import annotations

import os

# DDS on this machine only, in the simulator's domain: before rclpy is imported.
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", "42")  # scripts/run_sim.sh's default

import argparse
import math
import sys
import time
from collections import deque

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, WrenchStamped
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState

from sdf_rotation_ros.core import quaternion as quat
from sdf_rotation_ros.ros import messages

# config/microsat.yaml: inertia [kg m^2], the four RW-0.03 wheel axes (body), 2 mN m each
INERTIA = [4.20, -0.05, 0.03, -0.05, 3.90, 0.02, 0.03, 0.02, 2.80]
WHEEL_NAMES = ["rw_a", "rw_b", "rw_c", "rw_d"]
WHEEL_AXES = [0.816496476964, 0.0, 0.577350416216,
              0.0, 0.816496476964, 0.577350416216,
              -0.816496476964, 0.0, 0.577350416216,
              0.0, -0.816496476964, 0.577350416216]
RELIABLE = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
# How long (simulation time from its first sample) the controller waits for the grid's
# start on net_wrench before it counts time from its first sample and starts the slew
START_WAIT_NS = 1_000_000_000
# net_wrench as the node offers it: transient local, so its history (the grid's start, then
# each change of the net) reaches a controller that starts later
LATCHED = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.TRANSIENT_LOCAL)


def rotation_vector_to_quat(v: np.ndarray) -> quat.Quat:
    """exp of the rotation vector ``v`` [rad]."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return quat.normalize((1.0, 0.5 * v[0], 0.5 * v[1], 0.5 * v[2]))
    return quat.from_axis_angle(v, angle)


class AttitudeController(Node):
    """Star tracker + gyro attitude estimate, rate-limited quaternion PD, wheel mapping.

    ``truth``: also subscribe to ``pose`` (the simulator's true attitude) and keep the true
    pointing error, ``truth_log`` [(t [s] since the simulator's start, error [deg])].
    """

    def __init__(self, truth: bool = False, **kwargs) -> None:
        super().__init__("attitude_controller", **kwargs)
        p = self.declare_parameter
        self.log_period_ns = round(1e9 * p("log_period", 10.0).value)  # [s] of sim time
        self.target_angle = math.radians(p("target_angle_deg", 30.0).value)
        self.target_axis = list(p("target_axis", [0.0, 0.0, 1.0]).value)  # body axis
        omega_n = p("bandwidth", 0.12).value           # [rad/s] natural frequency
        zeta = p("damping", 0.9).value
        self.kp, self.kd = omega_n ** 2, 2.0 * zeta * omega_n
        self.max_rate = p("max_rate", 0.01).value       # [rad/s] slew rate limit
        self.max_wheel_torque = p("max_wheel_torque", 0.002).value  # [N m] per wheel
        self.control_period_ns = round(1e9 / p("control_rate", 20.0).value)
        mount = p("imu_mount", [0.0, 0.0, 0.0, 1.0]).value  # mount -> body, x, y, z, w
        self.q_BM = quat.from_xyzw(mount)
        self.inertia = np.array(p("inertia", INERTIA).value).reshape(3, 3)
        self.wheel_names = list(p("wheel_names", WHEEL_NAMES).value)
        axes = np.array(p("wheel_axes", WHEEL_AXES).value).reshape(-1, 3).T  # 3 x n
        self.A_pinv = np.linalg.pinv(axes)

        self.trackers: deque[tuple[int, quat.Quat]] = deque(maxlen=4)  # (stamp, q_NB)
        self.gyro: deque[tuple[int, np.ndarray]] = deque(maxlen=400)   # (stamp, omega_B)
        self.q_target: quat.Quat | None = None  # set from the first tracker sample
        self.next_control_ns: int | None = None
        self.last_imu_ns = self.last_tracker_ns = -1  # stamps of the latest samples
        self.error_deg = math.nan  # estimated pointing error at the last control instant
        self.last_command: tuple[int, list[float]] | None = None
        # (stamp [ns], estimated error [deg]) at each control instant; true (``pose``)
        self._log_ns: list[tuple[int, float]] = []
        self._truth_ns: list[tuple[int, float]] = []
        self.true_deg = math.nan  # the true error of the latest pose
        self.start_ns: int | None = None  # the grid's start (net_wrench), else the 1st stamp
        self.start_from = ""  # where start_ns came from
        self.target_ns: int | None = None  # the stamp of the slew's start
        self.next_log_ns: int | None = None

        self.pub = self.create_publisher(JointState, "wheels/command", RELIABLE)
        self.send = self.pub.publish  # run_stepped sends through the harness instead
        self.create_subscription(Imu, "imu", self.on_imu, RELIABLE)
        self.create_subscription(PoseWithCovarianceStamped, "star_tracker",
                                 self.on_tracker, RELIABLE)
        self.create_subscription(WrenchStamped, "net_wrench", self.on_net_wrench, LATCHED)
        self.truth = truth
        if truth:
            self.create_subscription(PoseStamped, "pose", self.on_pose, RELIABLE)

    # -- time ----------------------------------------------------------------------------
    def on_net_wrench(self, msg: WrenchStamped) -> None:
        """The first net_wrench of a grid is stamped with its first step: the earliest one
        received is the simulator's start (the node keeps its latest 10 changes; the
        example commands only wheels, which net_wrench does not carry)."""
        t_ns = messages.stamp_to_ns(msg.header.stamp)
        if self.start_from != "net_wrench" or t_ns < self.start_ns:
            self.start_ns, self.start_from = t_ns, "net_wrench"

    def _seen(self, t_ns: int) -> None:
        if self.start_ns is None:  # no net_wrench (yet): time from the first sample
            self.start_ns, self.start_from = t_ns, "first sample"

    def sim_time_s(self, t_ns: int) -> float:
        """Simulation time of stamp ``t_ns`` since the simulator's start [s]."""
        return (t_ns - (self.start_ns if self.start_ns is not None else t_ns)) * 1e-9

    @property
    def log(self) -> list[tuple[float, float]]:
        """(t [s] since the simulator's start, estimated error [deg]), each control instant."""
        return [(self.sim_time_s(t), e) for t, e in self._log_ns]

    @property
    def truth_log(self) -> list[tuple[float, float]]:
        """(t [s] since the simulator's start, true error [deg]), each pose (``truth``)."""
        return [(self.sim_time_s(t), e) for t, e in self._truth_ns]

    def on_pose(self, msg: PoseStamped) -> None:
        t_ns = messages.stamp_to_ns(msg.header.stamp)
        self._seen(t_ns)
        if self.q_target is None:
            return
        o = msg.pose.orientation
        self.true_deg = math.degrees(quat.angle_between((o.w, o.x, o.y, o.z), self.q_target))
        self._truth_ns.append((t_ns, self.true_deg))

    def status_line(self, t_ns: int) -> str:
        """What the controller logs at the control instant ``t_ns``."""
        line = (f"t = {self.sim_time_s(t_ns):8.2f} s  estimated pointing error "
                f"{self.error_deg:.4f} deg")
        if self.truth:
            line += (f"  true {self.true_deg:.4f} deg" if math.isfinite(self.true_deg)
                     else "  true (no pose yet)")
        return line

    # -- sensors -------------------------------------------------------------------------
    def on_tracker(self, msg: PoseWithCovarianceStamped) -> None:
        o = msg.pose.pose.orientation
        q_NB = quat.normalize((o.w, o.x, o.y, o.z))
        self.last_tracker_ns = messages.stamp_to_ns(msg.header.stamp)
        self._seen(self.last_tracker_ns)
        self.trackers.append((self.last_tracker_ns, q_NB))
        waiting = (self.start_from == "first sample"
                   and self.last_tracker_ns - self.start_ns < START_WAIT_NS)
        if self.q_target is None and not waiting:  # slew from the first attitude seen
            turn = quat.from_axis_angle(self.target_axis, self.target_angle)
            self.q_target = quat.multiply(q_NB, turn)  # about the body axis
            self.target_ns = self.last_tracker_ns
            self.get_logger().info(
                f"target: {math.degrees(self.target_angle):g} deg about body "
                f"{self.target_axis}, from t = {self.sim_time_s(self.target_ns):.2f} s "
                f"(simulation time since the simulator's start, from its {self.start_from})")

    def on_imu(self, msg: Imu) -> None:
        t_ns = self.last_imu_ns = messages.stamp_to_ns(msg.header.stamp)
        self._seen(t_ns)
        w = msg.angular_velocity
        self.gyro.append((t_ns, np.array(quat.rotate_body_to_inertial(self.q_BM,
                                                                      (w.x, w.y, w.z)))))
        if self.next_control_ns is None:  # on the grid start + k period: the same
            period = self.control_period_ns  # instants whichever sample came first
            self.next_control_ns = self.start_ns - (self.start_ns - t_ns) // period * period
        if t_ns >= self.next_control_ns:
            self.next_control_ns += self.control_period_ns
            self.control(t_ns)

    def estimate(self, t_ns: int) -> tuple[quat.Quat, np.ndarray] | None:
        """Attitude at ``t_ns`` from the latest tracker sample stamped before it and the
        gyro samples after that; the body rate: the mean gyro rate of the last period."""
        fixes = [f for f in self.trackers if f[0] < t_ns]
        if not fixes or not self.gyro:
            return None
        t, q = fixes[-1]
        for stamp, omega in self.gyro:  # each sample holds over the interval it ends
            if t < stamp <= t_ns:
                q = quat.multiply(q, rotation_vector_to_quat(omega * ((stamp - t) * 1e-9)))
                t = stamp
        recent = [w for s, w in self.gyro if t_ns - self.control_period_ns < s <= t_ns]
        return quat.normalize(q), np.mean(recent, axis=0)

    # -- control -------------------------------------------------------------------------
    def control(self, t_ns: int) -> None:
        est = self.estimate(t_ns)
        if est is None or self.q_target is None:
            return
        q, omega = est
        q_err = quat.multiply(quat.conjugate(self.q_target), q)
        e = 2.0 * np.array(q_err[1:]) * (1.0 if q_err[0] >= 0.0 else -1.0)  # shortest way
        omega_ref = -(self.kp / self.kd) * e
        speed = float(np.linalg.norm(omega_ref))
        if speed > self.max_rate:
            omega_ref *= self.max_rate / speed
        tau = -self.inertia @ (self.kd * (omega - omega_ref))
        u = -self.A_pinv @ tau  # body torque -A u = tau
        peak = float(np.max(np.abs(u)))
        if peak > self.max_wheel_torque:
            u *= self.max_wheel_torque / peak  # keep the torque direction
        self.error_deg = math.degrees(quat.angle_between(q, self.q_target))
        self._log_ns.append((t_ns, self.error_deg))
        msg = JointState(name=self.wheel_names, effort=[float(x) for x in u])
        messages.set_stamp(msg.header.stamp, t_ns)
        self.last_command = (t_ns, list(msg.effort))
        self.send(msg)
        if self.next_log_ns is None or t_ns >= self.next_log_ns:  # every log_period
            self.get_logger().info(self.status_line(t_ns))
            period = self.log_period_ns
            self.next_log_ns = self.start_ns + ((t_ns - self.start_ns) // period + 1) * period


# -- running it stepped (--stepped), for the test and the plot ------------------------------
def run_stepped(controller: AttitudeController, harness, duration_s: float,
                chunk_steps: int) -> list[tuple[float, float]]:
    """Step a paused master ``duration_s`` in chunks of ``chunk_steps`` (one control period
    or a divisor of it); after each chunk spin the controller until it has every IMU and
    tracker sample stamped in the chunk, and, when it has commanded, wait until the node
    has taken the command before the next step (so the run is deterministic). Returns the
    true pointing error from ``pose``: (t [s], error [deg])."""
    from rclpy.executors import SingleThreadedExecutor
    executor = SingleThreadedExecutor(context=controller.context)
    executor.add_node(controller)
    controller.send = lambda msg: None  # the command goes through the harness below
    cfg = harness.config
    if controller.start_from != "net_wrench":
        controller.start_ns, controller.start_from = cfg.start_time_ns, "start_time"
    errors: list[tuple[int, float]] = []  # (stamp [ns], true error [deg])
    steps = round(duration_s * 1e9 / harness.step_ns)
    imu_period, tracker_period = _device_periods(harness)
    done = 0
    while done < steps:
        t0 = harness.time_ns
        commanded = controller.last_command
        states = harness.step(chunk_steps)
        done += chunk_steps
        t1 = harness.time_ns
        due_imu = t1 - (t1 - cfg.start_time_ns) % imu_period
        due_trk = t1 - (t1 - cfg.start_time_ns) % tracker_period
        # the control law runs in on_imu: spin until it and on_tracker have the chunk's
        # last samples
        deadline = time.monotonic() + 20.0
        while ((due_imu > t0 and controller.last_imu_ns < due_imu)
               or (due_trk > t0 and controller.last_tracker_ns < due_trk)):
            if time.monotonic() > deadline:
                raise RuntimeError(f"no IMU/tracker sample of {t1 * 1e-9:.3f} s: "
                                   f"{controller.last_imu_ns}, {controller.last_tracker_ns}")
            executor.spin_once(timeout_sec=1.0)
        if controller.last_command is not commanded:  # returns once the node has it
            stamp_ns, efforts = controller.last_command
            harness.wheel_command(dict(zip(controller.wheel_names, efforts, strict=True)),
                                  stamp_ns)
        for s in states:
            if controller.q_target is not None:
                errors.append((s.stamp_ns,
                               math.degrees(quat.angle_between(s.q_NB, controller.q_target))))
    executor.remove_node(controller)
    return [(controller.sim_time_s(t), e) for t, e in errors]


def _device_periods(harness) -> tuple[int, int]:
    """IMU and star-tracker sample periods [ns] of the simulator (its parameters)."""
    from rcl_interfaces.srv import GetParameters

    req = GetParameters.Request(names=["imus.imu.rate", "star_trackers.star_tracker.rate"])
    res = harness.call(GetParameters, f"{harness.sim}/get_parameters", req)
    imu_hz, trk_hz = (v.double_value for v in res.values)
    return round(1e9 / imu_hz), round(1e9 / trk_hz)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stepped", action="store_true",
                        help="start a paused master attitude_sim and step it in lockstep")
    parser.add_argument("--duration", type=float, default=None,
                        help="[s] of simulation time from the slew's start (default: "
                             "200 with --stepped, until Ctrl-C without)")
    parser.add_argument("--truth", action="store_true",
                        help="also log the true pointing error, from the simulator's pose")
    parser.add_argument("--sim-log", default=os.devnull, help="with --stepped: the node's output")
    parser.add_argument("--plot", metavar="FILE",
                        help="at the end, write the pointing-error plot (PNG) here "
                             "(directories made; implies --truth)")
    args, ros_args = parser.parse_known_args()
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        parser.error(f"--duration: not a positive number of seconds: {args.duration}")
    rclpy.init(args=[sys.argv[0], *ros_args])
    if not args.stepped:
        return free_running_main(args)
    return stepped_main(args)


def free_running_main(args) -> int:
    """Next to a running node: until Ctrl-C or ``--duration`` s after the slew began."""
    node = AttitudeController(truth=args.truth or bool(args.plot))
    end_s = args.duration
    try:
        while rclpy.ok():
            rclpy.spin_once(node, timeout_sec=0.5)
            if (end_s is not None and node.target_ns is not None and node.last_imu_ns
                    > node.target_ns + end_s * 1e9):
                break
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    errors = node.truth_log or node.log
    if errors:
        print(f"pointing error ({'true' if node.truth_log else 'estimated'}), times since "
              f"the slew began at t = {node.sim_time_s(node.target_ns):.2f} s:")
        report(errors)
    if args.plot:
        if not node.truth_log:
            print("no pose received: nothing to plot", file=sys.stderr)
            return 1
        plot(node.truth_log, node.log, args.plot)
    return 0


def stepped_main(args) -> int:
    import signal
    import subprocess
    from pathlib import Path

    from sdf_rotation_ros.ros.harness import Harness, attitude_sim_executable

    repo = Path(__file__).resolve().parents[1]
    sim = subprocess.Popen([attitude_sim_executable(), "--ros-args", "--params-file",
                            str(repo / "config" / "microsat.yaml"),
                            "-p", "clock_mode:=master", "-p", "start_paused:=true",
                            "-p", "command_timing:=stamp"],
                           stdout=open(args.sim_log, "w"), stderr=subprocess.STDOUT)
    try:
        controller = AttitudeController(truth=args.truth)
        with Harness("/attitude_sim") as harness:
            errors = run_stepped(controller, harness,
                                 200.0 if args.duration is None else args.duration,
                                 controller.control_period_ns // harness.step_ns)
        report(errors)
        if args.plot:
            plot(errors, controller.log, args.plot)
    finally:
        sim.send_signal(signal.SIGINT)
        sim.wait(10)
        rclpy.try_shutdown()
    return 0




def settling(errors: list[tuple[float, float]], bound_deg: float) -> float:
    """First time after which the error stays below ``bound_deg``."""
    t_settle = errors[0][0]
    for t, e in errors:
        if e >= bound_deg:
            t_settle = t
    return t_settle


def report(errors: list[tuple[float, float]]) -> None:
    """Settling times (from the first error's time) and the last 50 s, on stdout."""
    t0 = errors[0][0]
    for bound in (1.0, 0.1, 0.01):
        if errors[-1][1] >= bound:
            print(f"not below {bound:g} deg at the end (t = {errors[-1][0] - t0:.2f} s)")
        else:
            print(f"settled below {bound:g} deg at t = {settling(errors, bound) - t0:.2f} s")
    tail = [e for t, e in errors if t - t0 > errors[-1][0] - t0 - 50.0]
    print(f"last 50 s: max {max(tail):.5f} deg, rms {math.sqrt(np.mean(np.square(tail))):.5f}"
          " deg")


def plot(errors, estimated, path: str) -> None:
    """The true (``errors``) and estimated pointing errors [deg] against time, to ``path``."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t0 = errors[0][0]
    t, e = np.array(errors).T
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.semilogy(t - t0, e, label="true (pose)")
    if estimated:
        te, ee = np.array(estimated).T
        ax.semilogy(te - t0, ee, lw=0.6, alpha=0.7, label="estimated (controller)")
    ax.set_xlabel("time since the slew began [s]")
    ax.set_ylabel("pointing error [deg]")
    ax.set_title("30 deg slew and hold: microsat.yaml, star tracker + gyro, 4 wheels")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
