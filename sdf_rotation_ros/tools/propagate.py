"""``propagate``: the simulator offline, as fast as the machine allows.

    propagate --params-file PARAMS.yaml --commands FILE_OR_BAG --duration S
              [--integrator rk4|euler] [--output BAG] [--csv FILE] [--start-time S]

Reads the node's own parameter file (its ``attitude_sim:`` or ``/**:`` section, same
defaults and validation), drives the same :class:`~sdf_rotation_ros.simulator.Simulator`
as the node, and writes what the live node would publish: ``pose``, ``twist`` and
``net_wrench`` into a rosbag2 bag (MCAP) and/or the scenario runner's CSV columns
``t,qw,qx,qy,qz,wx,wy,wz`` (q scalar first, sign-continuous; t [s] of simulation time).

Devices (when configured), in the bag exactly as the live node publishes them
(``ros/outputs.py``: same topics, types, frames, contents and offered QoS):
``attitude_lvlh`` (PoseStamped, frame ``<body>_lvlh``) and ``wheels/state`` (JointState:
angle, speed, applied motor torque) with every publication; ``/tf`` (TFMessage:
inertial → body, and inertial → ``<body>_lvlh`` with an orbit) with every publication;
``/tf_static`` (body → each IMU, star tracker and wheel frame, stamp 0) once at the start;
``<imu name>`` (Imu) and ``<star tracker name>`` (PoseWithCovarianceStamped) at their own
rates. Every message's log time is its header stamp (``/tf_static``: the run's start).
A schedule's fault rows (issue 23) add ``faults`` (diagnostic_msgs/DiagnosticArray,
latched), the active faults at each change as the node publishes them.
In the CSV, the publication rows get, after ``wz``, ``lvlh_qw,lvlh_qx,lvlh_qy,lvlh_qz``
(q_LB, body → LVLH, sign-continuous) with an orbit (circular or TLE),
``<wheel>_angle,<wheel>_speed,<wheel>_torque`` [rad, rad/s, N m] per wheel in
``wheel_names`` order and ``<magnetorquer>_dipole`` [A m², applied] per magnetorquer in
``magnetorquer_names`` order. Sensors are on
their own grids, so each gets a CSV of its own beside it, ``<csv>.<sensor name>.csv``:
an IMU ``t,gx,gy,gz,ax,ay,az`` (rate [rad/s] and specific force [m/s²], mount axes), a
star tracker ``t,qw,qx,qy,qz,cxx,cxy,cxz,cyy,cyz,czz`` (measured q_NB and its rotation
covariance [rad², inertial axes]; invalid samples have no row), a magnetometer
``t,bx,by,bz`` [T, sensor axes], a coarse sun sensor ``t,output``, a fine one
``t,sx,sy,sz`` (unit vector, sensor axes; invalid samples have no row). The same ``t`` [s].

Commands: a schedule (YAML or CSV, see :mod:`sdf_rotation_ros.schedule`) whose entries
(wrenches, wheel motor torques, magnetorquer dipoles) act from the first physics step at
or after their ``t`` (checked and run by :mod:`sdf_rotation_ros.offline`); or a rosbag2
bag with ``WrenchStamped`` topics and ``wheels/command`` and ``magnetorquers/command``
JointState topics, each acting from
its ``header.stamp`` (the node's ``command_timing: stamp`` rule). A bag with a
recorded ``net_wrench`` replays that alone for the wrenches (the net actually applied,
timeouts included; its wheel and magnetorquer commands still replay from their command
topics, with no timeout): a live run is then reproduced bit for bit. Exit code 2 with one
line on any bad input; nothing partial is left under the output names. A schedule entry
the simulator would
reject (unknown frame or wheel, over the command envelope, not finite) is refused before
the run, naming its file and line; a bag's commands are replayed as recorded, rejections
counted. SIGINT or SIGTERM during the run: one line, exit code 130 / 143, nothing written.

Summary: steps, times, counts; energy and |H| drift over torque-free spans (no external
torque; none with a disturbance torque). With wheels, the drift of the total angular
momentum R_NB H_B (wheels included; motor torques are internal) as a vector,
|H_N − H_N(span start)| / |H_N(span start)|; kinetic energy is not an invariant then
(motor work, friction) and is not reported.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

from ..bags import BagError
from ..bags.reader import DIAGNOSTIC_ARRAY, FAULTS_TOPIC
from ..config import ConfigError, SimConfig, build_config, load_params_file
from ..core import quaternion as quat
from ..core.checks import shown
from ..core.integrators import INTEGRATORS
from ..core.wrench import Wrench
from ..offline import PropagateError, check_schedule, run
from ..schedule import Command, FaultCommand, MagnetorquerCommand, WheelCommand

NET_WRENCH_TOPIC = "net_wrench"
FAULTS_QOS = "reliable keep_last 1 transient_local"  # latched, as the node's
CSV_HEADER = "t,qw,qx,qy,qz,wx,wy,wz"
# The latest simulation time a bag can hold [s]: a ROS stamp has int32 seconds.
MAX_STAMP_S = 2**31 - 1
# The latest simulation time of any run [s]: the core's times are int64 ns (its "never"
# is 2^63 - 1 ns, 9.22e9 s).
MAX_TIME_S = 9e9
# Physics steps a run may take: 10^10 take about 11 h here (250 000 steps/s end to end);
# above WARN_STEPS (about 7 minutes here) propagate says how many it is about to take.
MAX_STEPS = 10**10
WARN_STEPS = 10**8





def load_config(params_file: str | None, integrator: str | None = None) -> SimConfig:
    """The node's configuration from its parameter file (defaults without one)."""
    from ..config import default_values

    values = load_params_file(params_file) if params_file else default_values()
    if integrator is not None:
        values["integrator"] = integrator
    return build_config(values)


def load_commands(path: str, topics: Sequence[str] | None = None,
                  config: SimConfig | None = None
                  ) -> tuple[Sequence[Command], list[WheelCommand | MagnetorquerCommand], str]:
    """Wrench commands and device (wheel, magnetorquer) commands from a schedule file
    (checked against ``config`` when given, see :func:`check_schedule`) or a bag, each
    sorted by time; and a line saying which."""
    p = Path(path)
    if p.is_dir() or p.suffix in (".mcap", ".db3"):
        cmds, wheels, what = _bag_commands(path, topics)
        if config is not None:
            _check_bag_faults(config, path, wheels)
        return cmds, wheels, what
    if config is None:
        from ..config import default_values

        config = build_config(default_values())
    cmds, wheels = check_schedule(config, path)
    what = f"{len(cmds)} scheduled commands from {path}"
    n_mtq = sum(isinstance(c, MagnetorquerCommand) for c in wheels)
    n_faults = sum(isinstance(c, FaultCommand) for c in wheels)
    if len(wheels) > n_mtq + n_faults:
        what += f" and {len(wheels) - n_mtq - n_faults} wheel commands"
    if n_mtq:
        what += f" and {n_mtq} magnetorquer commands"
    if n_faults:
        what += f" and {n_faults} faults"
    return cmds, wheels, what


def _check_bag_faults(config: SimConfig, path: str,
                      commands: Sequence[WheelCommand | MagnetorquerCommand | FaultCommand]
                      ) -> None:
    """A bag's recorded fault changes must be faults of ``config`` (one line if not)."""
    from ..faults import FaultError, check

    for c in commands:
        if isinstance(c, FaultCommand):
            try:
                check(config, c.device, c.mode, c.value)
            except FaultError as exc:
                raise PropagateError(f"{path}: the fault change recorded at "
                                     f"{c.t_ns / 1e9:.9f} s: {exc}") from None


def _bag_commands(path: str, topics: Sequence[str] | None
                  ) -> tuple[list[Command], list[WheelCommand | MagnetorquerCommand], str]:
    """A bag's WrenchStamped commands (or its recorded net_wrench) and its wheels/command
    and magnetorquers/command JointState messages, each timed by header.stamp (with
    ``topics``, a JointState topic named ``…/magnetorquers/command`` is a magnetorquer
    one, any other a wheel one)."""
    from ..bags import (
        BagError,
        list_topics,
        read_fault_changes,
        read_magnetorquer_commands,
        read_wheel_commands,
        read_wrench_commands,
    )
    from ..bags.cdr import JOINT_STATE, WRENCH_STAMPED
    from ..bags.reader import MAGNETORQUER_COMMAND_TOPIC
    from ..bags.writer import _absolute

    try:
        available = list_topics(path)
        wrench_topics = wheel_topics = mtq_topics = None
        if topics is not None:
            chosen = [_absolute(t) for t in topics]
            joints = [t for t in chosen if available.get(t) == JOINT_STATE]
            mtq_topics = [t for t in joints if t.endswith("/" + MAGNETORQUER_COMMAND_TOPIC)]
            wheel_topics = [t for t in joints if t not in mtq_topics]
            wrench_topics = [t for t in chosen if t not in joints]
        wheel_records = read_wheel_commands(path, wheel_topics)
        mtq_records = read_magnetorquer_commands(path, mtq_topics)
        fault_records = read_fault_changes(path)
        if (wrench_topics is None and (wheel_records or mtq_records)
                and WRENCH_STAMPED not in available.values()):
            records = []  # a bag of wheel commands only
        elif wrench_topics == []:
            records = []
        else:
            records = read_wrench_commands(path, wrench_topics)
    except BagError as exc:
        raise PropagateError(str(exc)) from None
    if topics is None and any(r.topic.endswith(NET_WRENCH_TOPIC) for r in records):
        records = [r for r in records if r.topic.endswith(NET_WRENCH_TOPIC)]
        what = f"{len(records)} recorded net_wrench messages (the net applied live)"
    else:
        names = sorted({r.topic for r in records})
        what = f"{len(records)} WrenchStamped commands from {names}, timed by header.stamp"
    if wheel_records:
        names = sorted({r.topic for r in wheel_records})
        what += f"; {len(wheel_records)} wheel commands from {names}, timed by header.stamp"
    cmds = [Command(r.stamp_ns, r.topic, r.frame_id, tuple(r.force), tuple(r.torque))
            for r in records]
    cmds.sort(key=lambda c: c.t_ns)
    if mtq_records:
        names = sorted({r.topic for r in mtq_records})
        what += (f"; {len(mtq_records)} magnetorquer commands from {names}, timed by "
                 "header.stamp")
    wheels: list[WheelCommand | MagnetorquerCommand] = [
        WheelCommand(r.stamp_ns, r.topic, r.names, r.efforts) for r in wheel_records]
    wheels += [MagnetorquerCommand(r.stamp_ns, r.topic, r.names, r.dipoles)
               for r in mtq_records]
    if fault_records:
        what += (f"; {len(fault_records)} fault changes from "
                 f"{sorted({r.topic for r in fault_records})}, from their stamps")
        wheels += [FaultCommand(r.stamp_ns, r.device, r.mode, r.value) for r in fault_records]
    wheels.sort(key=lambda c: c.t_ns)  # stable: log order within a stamp
    return cmds, wheels, what


def first_pose_stamp(path: str) -> int | None:
    """Stamp [ns] of the first ``PoseStamped`` in a bag (the live run's grid origin), if it
    has one; read from its CDR by the package's own parser, like the bag's wheel commands,
    so that a message before it that rosbags refuses does not matter."""
    from ..bags.cdr import POSE_STAMPED
    from ..bags.reader import first_stamp

    first = first_stamp(path, POSE_STAMPED)
    return None if first is None else first[1]


class _CsvFile:
    """One CSV output written under a temporary name, moved into place on success."""

    def __init__(self, path: str, header: str, flag: str) -> None:
        self.path, self.flag = path, flag
        self.tmp = f"{path}.partial-{os.getpid()}"
        self.fh = None
        try:
            self.fh = open(self.tmp, "w", encoding="utf-8", newline="")
            self.fh.write(header + "\n")
        except OSError as exc:
            raise self.error(exc) from None

    def error(self, exc: OSError) -> PropagateError:
        """A failed CSV write (a full disk, say) named by the output the user gave."""
        return PropagateError(f"{self.flag} {self.path}: cannot write: "
                              f"{exc.strerror or exc}")

    def row(self, values: Sequence[float]) -> None:
        try:
            self.fh.write(",".join(repr(float(x)) for x in values) + "\n")  # type: ignore[union-attr]
        except OSError as exc:
            raise self.error(exc) from None

    def close(self, ok: bool) -> None:
        fh, self.fh = self.fh, None
        if fh is None:
            return
        if ok:
            try:
                fh.close()
            except OSError as exc:
                os.unlink(self.tmp)
                raise self.error(exc) from None
            os.replace(self.tmp, self.path)
            return
        try:
            fh.close()  # may fail again (the disk is still full): remove it anyway
        except OSError:
            pass
        try:
            os.unlink(self.tmp)
        except FileNotFoundError:
            pass


def _continuous(q: quat.Quat, previous: quat.Quat | None) -> quat.Quat:
    """``q`` or ``-q``, whichever is nearer ``previous`` (sign-continuous series)."""
    p = previous
    if p is not None and q[0] * p[0] + q[1] * p[1] + q[2] * p[2] + q[3] * p[3] < 0:
        return (-q[0], -q[1], -q[2], -q[3])
    return q


def sensor_csv_path(csv: str, name: str) -> str:
    """The CSV of the sensor ``name`` beside the ``--csv`` file."""
    return f"{csv}.{name}.csv"


def csv_header(config: SimConfig) -> str:
    """The publication CSV's header: ``t,q,omega``, then q_LB, per-wheel and
    per-magnetorquer columns."""
    cols = [CSV_HEADER]
    if config.has_orbit:
        cols.append("lvlh_qw,lvlh_qx,lvlh_qy,lvlh_qz")
    for n in config.wheel_names:
        cols.append(f"{n}_angle,{n}_speed,{n}_torque")
    for n in config.magnetorquer_names:
        cols.append(f"{n}_dipole")
    return ",".join(cols)


IMU_CSV_HEADER = "t,gx,gy,gz,ax,ay,az"
STAR_TRACKER_CSV_HEADER = "t,qw,qx,qy,qz,cxx,cxy,cxz,cyy,cyz,czz"
MAGNETOMETER_CSV_HEADER = "t,bx,by,bz"
COARSE_SUN_CSV_HEADER = "t,output"
FINE_SUN_CSV_HEADER = "t,sx,sy,sz"


class Outputs:
    """Bag and CSV writers, each into a temporary name renamed on success."""

    def __init__(self, config: SimConfig, bag: str | None, csv: str | None,
                 overwrite: bool = False, start_ns: int = 0) -> None:
        self.config = config
        self.bag_path, self.csv_path = bag, csv
        self.writer = None
        self.csv: _CsvFile | None = None
        self._sensor_csv: dict[str, _CsvFile] = {}
        self._prev_q: quat.Quat | None = None
        self._prev_lvlh: quat.Quat | None = None
        self._devices = None
        self._faults_topic: str | None = None
        self._active: dict[str, tuple[int, Any]] = {}  # device -> (since [ns], Fault)
        try:
            if bag:
                from ..bags import BagWriter

                self.writer = BagWriter(bag, overwrite=overwrite)
                self.writer.__enter__()
                for topic, kind in (("pose", "PoseStamped"), ("twist", "TwistStamped"),
                                    (NET_WRENCH_TOPIC, "WrenchStamped")):
                    self.writer.add_topic(topic, f"geometry_msgs/msg/{kind}")
                self._devices = _DeviceBag(self.writer, config, start_ns)
            if csv:
                self.csv = _CsvFile(csv, csv_header(config), "--csv")
                for spec, header in ([(s, IMU_CSV_HEADER) for s in config.imus]
                                     + [(s, STAR_TRACKER_CSV_HEADER)
                                        for s in config.star_trackers]
                                     + [(s, MAGNETOMETER_CSV_HEADER)
                                        for s in config.magnetometers]
                                     + [(s, COARSE_SUN_CSV_HEADER if s.type == "coarse"
                                         else FINE_SUN_CSV_HEADER)
                                        for s in config.sun_sensors]):
                    path = sensor_csv_path(csv, spec.name)
                    if os.path.lexists(path) and not overwrite:
                        raise PropagateError(f"{path} exists (use --overwrite)")
                    self._sensor_csv[spec.name] = _CsvFile(path, header, "--csv")
        except BaseException:
            self.close(ok=False)
            raise

    def samples(self, samples: list, t0_ns: int, readings: Sequence = ()) -> None:
        cfg = self.config
        writer, csv = self.writer, self.csv
        for s in samples:
            if writer is not None:
                writer.write_pose("pose", s.stamp_ns, cfg.inertial_frame_id,
                                  quat.to_xyzw(s.q_NB))
                writer.write_twist("twist", s.stamp_ns, cfg.body_frame_id, s.omega_B)
            if csv is not None:
                q = self._prev_q = _continuous(s.q_NB, self._prev_q)
                row = [(s.stamp_ns - t0_ns) / 1e9, *q, *s.omega_B]
                if s.q_LB is not None:
                    ql = self._prev_lvlh = _continuous(s.q_LB, self._prev_lvlh)
                    row += ql
                w = s.wheels
                if w is not None:
                    for i in range(len(w.speed_rad_s)):
                        row += (w.angle_rad[i], w.speed_rad_s[i], w.torque_Nm[i])
                if s.magnetorquers is not None:
                    row += s.magnetorquers.dipole_Am2
                csv.row(row)
        if self._devices is not None:
            self._devices.write(samples, readings)
        if self._sensor_csv:
            for r in readings:
                out = self._sensor_csv[r.name]
                t = (r.stamp_ns - t0_ns) / 1e9
                if hasattr(r, "rate_M"):
                    out.row((t, *r.rate_M, *r.accel_M))
                elif hasattr(r, "b_S"):
                    out.row((t, *r.b_S))
                elif hasattr(r, "kind"):
                    if r.kind == "coarse":
                        out.row((t, r.output))
                    elif r.valid:
                        out.row((t, *r.vector_S))
                elif r.valid:
                    c = r.covariance_N
                    out.row((t, *r.q_NB, c[0][0], c[0][1], c[0][2], c[1][1], c[1][2],
                             c[2][2]))

    def wrench(self, t_ns: int, w: Wrench) -> None:
        if self.writer is not None:
            self.writer.write_wrench(NET_WRENCH_TOPIC, t_ns, self.config.body_frame_id,
                                     w.force_B, w.torque_B)

    def faults(self, changes: Sequence[tuple[int, Any]]) -> None:
        """Fault changes ``(t_ns it acts from, Fault)``, in order: in the bag, on
        ``faults`` (DiagnosticArray, latched), the full set of active faults at each time a
        change acts from (header.stamp = that time; one WARN status per faulted device:
        name = device, message = mode, values ``mode``, ``value`` (repr of the floats
        list), ``since_s``), as the node publishes it."""
        if self.writer is None:
            return
        from ..bags import cdr

        if self._faults_topic is None:
            self._faults_topic = self.writer.add_topic(FAULTS_TOPIC, DIAGNOSTIC_ARRAY,
                                                       FAULTS_QOS)
        for k, (t_ns, f) in enumerate(changes):
            if f.active:
                self._active[f.device] = (t_ns, f)
            else:
                self._active.pop(f.device, None)
            if k + 1 < len(changes) and changes[k + 1][0] == t_ns:
                continue  # one message for all the changes acting from one time
            statuses = [(1, d, g.mode, "", (("mode", g.mode),
                                             ("value", repr([float(x) for x in g.value])),
                                             ("since_s", repr(since / 1e9))))
                        for d, (since, g) in self._active.items()]
            self.writer.write_raw(self._faults_topic, t_ns,
                                  cdr.diagnostic_array_cdr(t_ns, "", statuses))

    def close(self, ok: bool) -> None:
        """Move the outputs into place (``ok``), or remove every trace of them."""
        if self.writer is not None:
            writer, self.writer = self.writer, None
            exc = None if ok else PropagateError("propagate failed")
            writer.__exit__(type(exc) if exc else None, exc, None)
        files = [f for f in (self.csv, *self._sensor_csv.values()) if f is not None]
        self.csv, self._sensor_csv = None, {}
        failure = None
        for f in files:
            try:
                f.close(ok and failure is None)
            except PropagateError as exc:
                failure = failure or exc
        if failure is not None:
            for f in files:  # the ones already moved into place go too
                if os.path.lexists(f.path) and ok:
                    try:
                        os.unlink(f.path)
                    except OSError:
                        pass
            raise failure


class _DeviceBag:
    """The device topics of ``ros/outputs.py``'s DeviceOutputs in the bag, packed as CDR
    (``bags/cdr.py``): same names, types, frames, contents and offered QoS."""

    STATE_QOS = "reliable keep_last 10 volatile"
    TF_QOS = "reliable keep_last 100 volatile"
    TF_STATIC_QOS = "reliable keep_last 1 transient_local"

    def __init__(self, writer, config: SimConfig, start_ns: int) -> None:
        from ..bags import cdr
        from ..models.reaction_wheels import q_BW

        cfg = config
        self.writer = writer
        inertial, body = cfg.inertial_frame_id, cfg.body_frame_id
        self.lvlh = self.wheels = self.tf = None
        lvlh_frame = f"{body}_lvlh"
        if cfg.orbit is not None:
            self.lvlh = writer.add_topic("attitude_lvlh", cdr.POSE_STAMPED, self.STATE_QOS)
            self.lvlh_frame = lvlh_frame
        if cfg.wheels:
            self.wheels = writer.add_topic("wheels/state", cdr.JOINT_STATE, self.STATE_QOS)
            self.wheels_packer = cdr.JointStatePacker(cfg.wheel_names)
        # a writer per sensor, by its (unique) name: ros/device_publishers.py's publishers
        self.sensors: dict[str, Callable[[Any], None]] = {}
        for spec in cfg.imus:
            self.sensors[spec.name] = self._imu(spec)
        for spec in cfg.star_trackers:
            self.sensors[spec.name] = self._tracker(spec, inertial)
        for spec in cfg.magnetometers:
            self.sensors[spec.name] = self._magnetometer(spec)
        for spec in cfg.sun_sensors:
            self.sensors[spec.name] = self._sun_sensor(spec)
        self.torquers = None
        if cfg.magnetorquers:
            self.torquers = writer.add_topic("magnetorquers/state", cdr.JOINT_STATE,
                                             self.STATE_QOS)
            self.torquers_packer = cdr.EffortPacker([m.name for m in cfg.magnetorquers])
        if cfg.publish_tf:
            pairs = [(inertial, body)]
            if self.lvlh is not None:
                pairs.append((inertial, lvlh_frame))
            self.tf = writer.add_topic("/tf", cdr.TF_MESSAGE, self.TF_QOS)
            self.tf_packer = cdr.TfPacker(pairs)
            static = ([(body, s.name, s.q_BM, s.r_B) for s in cfg.imus]
                      + [(body, s.name, s.q_BS, (0.0, 0.0, 0.0)) for s in cfg.star_trackers]
                      + [(body, w.name, q_BW(w.unit_axis_B), (0.0, 0.0, 0.0))
                         for w in cfg.wheels]
                      + [(body, s.name, s.q_BS, (0.0, 0.0, 0.0))
                         for s in (*cfg.magnetometers, *cfg.sun_sensors)]
                      + [(body, m.name, q_BW(m.unit_axis_B), (0.0, 0.0, 0.0))
                         for m in cfg.magnetorquers])
            if static:
                topic = writer.add_topic("/tf_static", cdr.TF_MESSAGE, self.TF_STATIC_QOS)
                packer = cdr.TfPacker([(p, c) for p, c, _, _ in static])
                writer.write_raw(topic, start_ns, packer.pack(
                    [0] * len(static), [q for _, _, q, _ in static],
                    [tuple(r) for _, _, _, r in static]))

    def _imu(self, spec: Any) -> Callable[[Any], None]:
        from ..bags import cdr

        topic = self.writer.add_topic(spec.name, cdr.IMU, self.STATE_QOS)
        pack = cdr.ImuPacker(spec.name, spec.rate_covariance()[0][0],
                             spec.accel_covariance()[0][0]).pack
        return lambda r: self.writer.write_raw(topic, r.stamp_ns,
                                               pack(r.stamp_ns, r.rate_M, r.accel_M))

    def _tracker(self, spec: Any, inertial: str) -> Callable[[Any], None]:
        from ..bags import cdr

        topic = self.writer.add_topic(spec.name, cdr.POSE_WITH_COVARIANCE_STAMPED,
                                      self.STATE_QOS)
        pack = cdr.AttitudeCovariancePacker(inertial).pack
        return lambda r: self.writer.write_raw(topic, r.stamp_ns,
                                               pack(r.stamp_ns, r.q_NB, r.covariance_N))

    def _magnetometer(self, spec: Any) -> Callable[[Any], None]:
        from ..bags import cdr

        topic = self.writer.add_topic(spec.name, cdr.MAGNETIC_FIELD, self.STATE_QOS)
        pack = cdr.MagneticFieldPacker(spec.name, spec.covariance()).pack
        return lambda r: self.writer.write_raw(topic, r.stamp_ns, pack(r.stamp_ns, r.b_S))

    def _sun_sensor(self, spec: Any) -> Callable[[Any], None]:
        from ..bags import cdr

        if spec.type == "coarse":
            topic = self.writer.add_topic(spec.name, cdr.ILLUMINANCE, self.STATE_QOS)
            pack = cdr.IlluminancePacker(spec.name, spec.noise ** 2).pack
            return lambda r: self.writer.write_raw(topic, r.stamp_ns,
                                                   pack(r.stamp_ns, r.output))
        topic = self.writer.add_topic(spec.name, cdr.VECTOR3_STAMPED, self.STATE_QOS)
        pack_v = cdr.Vector3StampedPacker(spec.name).pack

        def fine(r: Any) -> None:
            if r.valid:  # as the node: nothing when invalid
                self.writer.write_raw(topic, r.stamp_ns, pack_v(r.stamp_ns, r.vector_S))
        return fine

    def write(self, samples: list, readings: Sequence) -> None:
        w = self.writer
        for s in samples:
            t = s.stamp_ns
            if self.lvlh is not None and s.q_LB is not None:
                w.write_pose(self.lvlh, t, self.lvlh_frame, quat.to_xyzw(s.q_LB))
            if self.wheels is not None and s.wheels is not None:
                ws = s.wheels
                w.write_raw(self.wheels, t, self.wheels_packer.pack(
                    t, ws.angle_rad, ws.speed_rad_s, ws.torque_Nm))
            mt = getattr(s, "magnetorquers", None)
            if self.torquers is not None and mt is not None:
                w.write_raw(self.torquers, t, self.torquers_packer.pack(t, mt.dipole_Am2))
            if self.tf is not None:
                if self.lvlh is not None and s.q_LB is not None:
                    q_NL = quat.multiply(s.q_NB, quat.conjugate(s.q_LB))
                    data = self.tf_packer.pack_rotations(t, s.q_NB, q_NL)
                else:
                    data = self.tf_packer.pack_rotations(t, s.q_NB)
                w.write_raw(self.tf, t, data)
        for r in readings:
            self.sensors[r.name](r)


def main(argv: Sequence[str] | None = None) -> int:
    """Command line entry point; returns the exit code."""
    parser = argparse.ArgumentParser(prog="propagate", description=__doc__.split("\n\n")[0])
    parser.add_argument("--params-file", help="the node's ROS 2 parameter file")
    parser.add_argument("--commands", help="schedule (.yaml/.csv) or rosbag2 bag")
    parser.add_argument("--topics", nargs="+", help="bag topics to take commands from")
    parser.add_argument("--duration", type=float, required=True, help="simulated seconds")
    parser.add_argument("--integrator", choices=sorted(INTEGRATORS))
    parser.add_argument("--start-time", type=float, help="simulation time of the first step "
                        "[s]; default: a recorded net_wrench's first stamp (the live grid's "
                        "start), else a bag's first pose stamp, else 0")
    parser.add_argument("--output", help="rosbag2 bag (MCAP) to write")
    parser.add_argument("--csv", help="CSV file to write (t,qw,qx,qy,qz,wx,wy,wz; with "
                        "devices also q_LB and wheel columns, and <csv>.<sensor>.csv per "
                        "sensor)")
    parser.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    args = parser.parse_args(argv)
    outputs = None
    try:
        check_times(args.duration, args.start_time, bool(args.output))
        check_paths(args)
        config = load_config(args.params_file, args.integrator)
        check_steps(args.duration, args.start_time, config)
        commands, wheel_commands, what = (
            load_commands(args.commands, args.topics, config) if args.commands
            else ([], [], ""))
        start_ns = 0
        if args.start_time is not None:
            start_ns = round(args.start_time * 1e9)
        elif "net_wrench" in what and commands:
            start_ns = commands[0].t_ns  # the node publishes one when its grid starts
        elif args.commands and Path(args.commands).is_dir():
            start_ns = first_pose_stamp(args.commands) or 0
        if "net_wrench" in what:
            # the recorded net already holds every timeout: replay it held until replaced
            config = replace(config, command_timeout_ns=0)
        outputs = (Outputs(config, args.output, args.csv, args.overwrite, start_ns)
                   if (args.output or args.csv) else None)
        if what and not args.quiet:
            print(f"commands: {what}", file=sys.stderr)
        if args.output and start_ns / 1e9 + args.duration > MAX_STAMP_S:
            raise PropagateError(f"the run would end at {start_ns / 1e9 + args.duration:.9g} s "
                                 f"of simulation time, beyond the {MAX_STAMP_S} s a ROS stamp "
                                 "in the bag can hold")
        summary = run(config, commands, args.duration, start_ns, outputs,
                      progress=not args.quiet, wheel_commands=wheel_commands)
        if outputs is not None:
            _commit(outputs)
            outputs = None
    except (PropagateError, ConfigError, BagError) as exc:
        print(f"propagate: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"propagate: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return 2
    finally:
        if outputs is not None:
            outputs.close(ok=False)
    if not args.quiet:
        for line in summary.lines():
            print(line)
    return 0


def check_times(duration_s: float, start_s: float | None, bag: bool) -> None:
    """Refuse a ``--duration`` [s] or ``--start-time`` [s] no run can have."""
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise PropagateError(f"--duration must be a positive number of seconds, got "
                             f"{duration_s!r}")
    if start_s is not None and not (math.isfinite(start_s) and 0 <= start_s <= MAX_TIME_S):
        raise PropagateError(f"--start-time must be a number of seconds in [0, {MAX_TIME_S:g}] "
                             f"(simulation time is int64 ns), got {start_s!r}")
    if bag and (start_s or 0.0) + duration_s > MAX_STAMP_S:
        raise PropagateError(f"--start-time {start_s or 0.0:g} s + --duration {duration_s:g} s "
                             f"ends beyond {MAX_STAMP_S} s: a ROS stamp in the bag (--output) "
                             "holds int32 seconds")


def check_steps(duration_s: float, start_s: float | None, config: SimConfig) -> None:
    """Refuse a run of more than :data:`MAX_STEPS` physics steps or ending beyond
    :data:`MAX_TIME_S`; say so above :data:`WARN_STEPS`."""
    steps = duration_s * 1e9 / config.step_ns
    if steps > MAX_STEPS:
        raise PropagateError(
            f"--duration {duration_s:g} s is {steps:.3g} physics steps at "
            f"{config.physics_rate:g} Hz, more than the {MAX_STEPS:.0e} a run may take (about "
            "11 h at 250 000 steps/s); split it, or lower physics_rate")
    if (start_s or 0.0) + duration_s > MAX_TIME_S:
        raise PropagateError(f"--start-time {start_s or 0.0:g} s + --duration {duration_s:g} s "
                             f"ends beyond {MAX_TIME_S:g} s (simulation time is int64 ns)")
    if steps > WARN_STEPS:
        print(f"propagate: {steps:.3g} physics steps ahead (about "
              f"{steps / 250_000 / 60:.0f} min at 250 000 steps/s)", file=sys.stderr)


def check_paths(args: argparse.Namespace) -> None:
    """Refuse outputs that exist (without ``--overwrite``), two outputs with one name, and
    an output that is an input: before anything is written."""
    outs = [(flag, path) for flag, path in (("--output", args.output), ("--csv", args.csv))
            if path]
    for _, path in outs:
        if os.path.lexists(path) and not args.overwrite:
            raise PropagateError(f"{path} exists (use --overwrite)")
    ins = [(flag, path) for flag, path in (("--commands", args.commands),
                                           ("--params-file", args.params_file)) if path]
    for i, (flag, path) in enumerate(outs):
        for other_flag, other in outs[i + 1:] + ins:
            if os.path.realpath(path) == os.path.realpath(other):
                raise PropagateError(f"{flag} and {other_flag} both name {shown(path)}: "
                                     "give each output its own name")


def _commit(outputs: Outputs) -> None:
    """Move the finished outputs into place; a SIGINT/SIGTERM arriving meanwhile is
    ignored (the run is complete and so are its files)."""
    from ..interrupts import interrupt

    blocked = signal.pthread_sigmask(signal.SIG_BLOCK, (signal.SIGINT, signal.SIGTERM))
    try:
        outputs.close(ok=True)
        for s in (signal.SIGINT, signal.SIGTERM):
            if signal.getsignal(s) is interrupt:
                signal.signal(s, signal.SIG_IGN)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, blocked)


if __name__ == "__main__":
    sys.exit(main())
