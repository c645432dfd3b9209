"""``propagate``: the simulator offline, as fast as the machine allows.

    propagate --params-file PARAMS.yaml --commands FILE_OR_BAG --duration S
              [--integrator rk4|euler] [--output BAG] [--csv FILE] [--start-time S]

Reads the node's own parameter file (its ``attitude_sim:`` or ``/**:`` section, same
defaults and validation), drives the same :class:`~sdf_rotation_ros.simulator.Simulator`
as the node, and writes what the live node would publish: ``pose``, ``twist`` and
``net_wrench`` into a rosbag2 bag (MCAP) and/or the scenario runner's CSV columns
``t,qw,qx,qy,qz,wx,wy,wz`` (q scalar first, sign-continuous; t [s] of simulation time).

Commands: a schedule (YAML or CSV, see :mod:`.schedule`) whose entries act from the first
physics step at or after their ``t``; or a rosbag2 bag with ``WrenchStamped`` topics, each
acting from its ``header.stamp`` (the node's ``command_timing: stamp`` rule). A bag with a
recorded ``net_wrench`` replays that alone (the net actually applied, timeouts included):
a live run is then reproduced bit for bit. Exit code 2 with one line on any bad input;
nothing partial is left under the output names. A schedule entry the simulator would
reject (unknown frame, over the command envelope) is refused before the run, naming its
file and line; a bag's commands are replayed as recorded, rejections counted. SIGINT or
SIGTERM during the run: one line, exit code 130 / 143, nothing written.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import time
from array import array
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

from ..bags import BagError
from ..config import ConfigError, SimConfig, build_config, load_params_file
from ..core import quaternion as quat
from ..core.checks import shown
from ..core.integrators import INTEGRATORS
from ..core.wrench import Wrench
from ..simulator import Simulator

NET_WRENCH_TOPIC = "net_wrench"
CSV_HEADER = "t,qw,qx,qy,qz,wx,wy,wz"
CHUNK_PUBLICATIONS = 1000  # publications per burst between progress updates
# The latest simulation time a bag can hold [s]: a ROS stamp has int32 seconds.
MAX_STAMP_S = 2**31 - 1
# The latest simulation time of any run [s]: the core's times are int64 ns (its "never"
# is 2^63 - 1 ns, 9.22e9 s).
MAX_TIME_S = 9e9
# Physics steps a run may take: 10^10 take about 11 h here (250 000 steps/s end to end);
# above WARN_STEPS (about 7 minutes here) propagate says how many it is about to take.
MAX_STEPS = 10**10
WARN_STEPS = 10**8


class PropagateError(ValueError):
    """Bad input to propagate: one line, exit code 2."""


@dataclass(frozen=True)
class Command:
    """A wrench command for the simulator: acts from ``t_ns`` [ns of simulation time]."""

    t_ns: int
    topic: str
    frame_id: str
    force: tuple[float, float, float]
    torque: tuple[float, float, float]


@dataclass
class Summary:
    """What a run did: counts, times [s], final state, worst invariant drift."""

    steps: int = 0
    simulated_s: float = 0.0
    wall_s: float = 0.0
    publications: int = 0
    commands_accepted: int = 0
    rejected: dict[str, int] = field(default_factory=dict)
    q_NB: quat.Quat = quat.IDENTITY
    omega_B: quat.Vec3 = (0.0, 0.0, 0.0)
    energy_drift: float = 0.0  # max relative change of kinetic energy over torque-free spans
    momentum_drift: float = 0.0  # same for |H|
    torque_free_s: float = 0.0
    fault: str | None = None

    def lines(self) -> list[str]:
        rtf = self.simulated_s / self.wall_s if self.wall_s > 0 else math.inf
        q = quat.to_xyzw(self.q_NB)
        out = [
            f"steps: {self.steps}  simulated: {self.simulated_s:.6f} s  wall: {self.wall_s:.3f} s"
            f"  real-time factor: {rtf:.1f}  ({self.steps / max(self.wall_s, 1e-9):.0f} steps/s)",
            f"publications: {self.publications}  commands accepted: {self.commands_accepted}"
            + (f"  rejected: {self.rejected}" if self.rejected else ""),
            f"final q_NB (x, y, z, w): [{q[0]:+.12f}, {q[1]:+.12f}, {q[2]:+.12f}, {q[3]:+.12f}]",
            f"final omega_B [rad/s]: [{self.omega_B[0]:+.12e}, {self.omega_B[1]:+.12e}, "
            f"{self.omega_B[2]:+.12e}]",
            f"torque-free spans: {self.torque_free_s:.3f} s, max relative drift of energy "
            f"{self.energy_drift:.3e}, of |H| {self.momentum_drift:.3e}",
        ]
        if self.fault:
            out.append(f"state envelope: {self.fault}")
        return out


def load_config(params_file: str | None, integrator: str | None = None) -> SimConfig:
    """The node's configuration from its parameter file (defaults without one)."""
    from ..config import default_values

    values = load_params_file(params_file) if params_file else default_values()
    if integrator is not None:
        values["integrator"] = integrator
    return build_config(values)


class CommandTable(Sequence[Command]):
    """Commands held compactly (64 bytes each: a 200 000-entry schedule takes 13 MB, where
    :class:`Command` objects took ~90 MB); indexing builds the :class:`Command`."""

    def __init__(self) -> None:
        self._t = array("q")
        self._values = array("d")  # force x, y, z, torque x, y, z per command
        self._source = array("L")
        self._sources: list[tuple[str, str]] = []  # (topic, frame_id)
        self._index: dict[tuple[str, str], int] = {}

    def append(self, t_ns: int, topic: str, frame_id: str, force: Sequence[float],
               torque: Sequence[float]) -> None:
        key = (topic, frame_id)
        k = self._index.get(key)
        if k is None:
            k = self._index[key] = len(self._sources)
            self._sources.append(key)
        self._t.append(t_ns)
        self._values.extend((*force, *torque))
        self._source.append(k)

    def __len__(self) -> int:
        return len(self._t)

    def __getitem__(self, i):  # type: ignore[override]  # (int only, as run() indexes)
        topic, frame_id = self._sources[self._source[i]]
        v = self._values[6 * i: 6 * i + 6]
        return Command(self._t[i], topic, frame_id, (v[0], v[1], v[2]), (v[3], v[4], v[5]))

    def __iter__(self) -> Iterator[Command]:
        return (self[i] for i in range(len(self)))


def check_schedule(config: SimConfig, path: str) -> CommandTable:
    """A schedule's commands, each checked as the simulator will check it (frame, finite,
    command envelope, the net over sources); the first it would reject is a
    :class:`PropagateError` naming the file and line.

    The verdict is the run's: the simulator bounds the net by each source's newest
    command, held or timed out, which depends on the order of the commands, not on time.
    """
    from .schedule import ScheduleError, iter_schedule

    sim = Simulator(replace(config, command_timing="receipt"))  # stamps: the run's own
    table = CommandTable()
    try:
        for line, e in iter_schedule(path):
            rejection = sim.command(e.t_ns, e.topic, e.frame_id, e.force, e.torque)
            if rejection is not None:
                raise PropagateError(f"{path}:{line}: the simulator would reject it "
                                     f"({rejection.reason}): {rejection.message}")
            sim.take_commands_due(e.t_ns)  # apply it: the queue stays one per source
            table.append(e.t_ns, e.topic, e.frame_id, e.force, e.torque)
    except ScheduleError as exc:
        raise PropagateError(str(exc)) from None
    return table


def load_commands(path: str, topics: Sequence[str] | None = None,
                  config: SimConfig | None = None) -> tuple[Sequence[Command], str]:
    """Commands from a schedule file (checked against ``config`` when given, see
    :func:`check_schedule`) or a bag, sorted by time; and a line saying which."""
    p = Path(path)
    if p.is_dir() or p.suffix in (".mcap", ".db3"):
        from ..bags import BagError, read_wrench_commands

        try:
            records = read_wrench_commands(path, topics)
        except BagError as exc:
            raise PropagateError(str(exc)) from None
        if topics is None and any(r.topic.endswith(NET_WRENCH_TOPIC) for r in records):
            records = [r for r in records if r.topic.endswith(NET_WRENCH_TOPIC)]
            what = f"{len(records)} recorded net_wrench messages (the net applied live)"
        else:
            names = sorted({r.topic for r in records})
            what = f"{len(records)} WrenchStamped commands from {names}, timed by header.stamp"
        cmds = [Command(r.stamp_ns, r.topic, r.frame_id, tuple(r.force), tuple(r.torque))
                for r in records]
        cmds.sort(key=lambda c: c.t_ns)
        return cmds, what
    if config is None:
        from ..config import default_values

        config = build_config(default_values())
    cmds = check_schedule(config, path)
    return cmds, f"{len(cmds)} scheduled commands from {path}"


def first_pose_stamp(path: str) -> int | None:
    """Stamp of the first ``pose`` in a bag (the live run's grid origin), if it has one."""
    from ..bags import read_messages

    for m in read_messages(path):
        if m.msgtype == "geometry_msgs/msg/PoseStamped":
            try:
                return m.msg.header.stamp.sec * 1_000_000_000 + m.msg.header.stamp.nanosec
            except AttributeError:
                raise PropagateError(f"{path}: topic {m.topic}: its PoseStamped definition in "
                                     "the bag has no header.stamp") from None
    return None


class Outputs:
    """Bag and CSV writers, each into a temporary name renamed on success."""

    def __init__(self, config: SimConfig, bag: str | None, csv: str | None,
                 overwrite: bool = False) -> None:
        self.config = config
        self.bag_path, self.csv_path = bag, csv
        self.writer = None
        self.csv = None
        self._prev_q: quat.Quat | None = None
        if bag:
            from ..bags import BagWriter

            self.writer = BagWriter(bag, overwrite=overwrite)
            self.writer.__enter__()
            for topic, kind in (("pose", "PoseStamped"), ("twist", "TwistStamped"),
                                (NET_WRENCH_TOPIC, "WrenchStamped")):
                self.writer.add_topic(topic, f"geometry_msgs/msg/{kind}")
        if csv:
            self._csv_tmp = f"{csv}.partial-{os.getpid()}"
            try:
                self.csv = open(self._csv_tmp, "w", encoding="utf-8", newline="")
                self.csv.write(CSV_HEADER + "\n")
            except OSError as exc:
                raise self._csv_error(exc) from None

    def _csv_error(self, exc: OSError) -> PropagateError:
        """A failed CSV write (a full disk, say) named by the output the user gave."""
        return PropagateError(f"--csv {self.csv_path}: cannot write: "
                              f"{exc.strerror or exc}")

    def samples(self, samples: list, t0_ns: int) -> None:
        cfg = self.config
        for s in samples:
            if self.writer is not None:
                self.writer.write_pose("pose", s.stamp_ns, cfg.inertial_frame_id,
                                       quat.to_xyzw(s.q_NB))
                self.writer.write_twist("twist", s.stamp_ns, cfg.body_frame_id, s.omega_B)
            if self.csv is not None:
                q = s.q_NB
                p = self._prev_q
                if p is not None and q[0] * p[0] + q[1] * p[1] + q[2] * p[2] + q[3] * p[3] < 0:
                    q = (-q[0], -q[1], -q[2], -q[3])
                self._prev_q = q
                row = ((s.stamp_ns - t0_ns) / 1e9, *q, *s.omega_B)
                try:
                    self.csv.write(",".join(repr(float(x)) for x in row) + "\n")
                except OSError as exc:
                    raise self._csv_error(exc) from None

    def wrench(self, t_ns: int, w: Wrench) -> None:
        if self.writer is not None:
            self.writer.write_wrench(NET_WRENCH_TOPIC, t_ns, self.config.body_frame_id,
                                     w.force_B, w.torque_B)

    def close(self, ok: bool) -> None:
        """Move the outputs into place (``ok``), or remove every trace of them."""
        if self.writer is not None:
            writer, self.writer = self.writer, None
            exc = None if ok else PropagateError("propagate failed")
            writer.__exit__(type(exc) if exc else None, exc, None)
        if self.csv is not None:
            fh, self.csv = self.csv, None
            if ok:
                try:
                    fh.close()
                except OSError as exc:
                    os.unlink(self._csv_tmp)
                    raise self._csv_error(exc) from None
                os.replace(self._csv_tmp, self.csv_path)
            else:
                try:
                    fh.close()  # may fail again (the disk is still full): remove it anyway
                except OSError:
                    pass
                try:
                    os.unlink(self._csv_tmp)
                except FileNotFoundError:
                    pass


def _invariants(sim: Simulator) -> tuple[float, float]:
    return sim.kinetic_energy(), math.hypot(*sim.angular_momentum_N())


def _relative(value: float, start: float) -> float:
    """Relative change from ``start`` (absolute when it starts at zero, e.g. at rest)."""
    return abs(value - start) / start if start else abs(value - start)


def run(config: SimConfig, commands: list[Command], duration_s: float, start_ns: int = 0,
        outputs: Outputs | None = None, progress: bool = False) -> Summary:
    """Propagate ``duration_s`` from ``start_ns`` applying ``commands``; write ``outputs``.

    The run goes in chunks that end where the next command or timeout acts, so the net
    torque is constant over each chunk and torque-free spans are known exactly.
    """
    sim = Simulator(config)
    sim.record_wrench_changes()
    sim.start(start_ns)
    step_ns = config.step_ns
    total_steps = round(duration_s * 1e9) // step_ns
    max_chunk = CHUNK_PUBLICATIONS * config.steps_per_publish
    summary = Summary()
    span: tuple[int, float, float] | None = None  # torque-free span: start [ns], E, |H|
    free_ns = 0
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=total_steps, unit="step", unit_scale=True, disable=None,
                   file=sys.stderr, desc="propagate", leave=False)
    wall0 = time.perf_counter()
    i = 0
    done = 0
    while done < total_steps:
        now_ns = sim.time_ns
        while i < len(commands) and commands[i].t_ns <= now_ns:
            c = commands[i]
            sim.command(c.t_ns, c.topic, c.frame_id, c.force, c.torque, stamp_ns=c.t_ns)
            i += 1
        event = sim.next_command_event_ns()
        if i < len(commands):
            event = min(event, commands[i].t_ns)
        # steps from now until the step at which the next event acts (at least one)
        n = min(max_chunk, total_steps - done, max(1, -((now_ns - event) // step_ns)))
        e0, h0 = _invariants(sim)
        samples = sim.step(n)
        done += n
        if sim.net_wrench.torque_B == (0.0, 0.0, 0.0):
            if span is None:
                span = (now_ns, e0, h0)
        elif span is not None:
            summary.energy_drift = max(summary.energy_drift, _relative(e0, span[1]))
            summary.momentum_drift = max(summary.momentum_drift, _relative(h0, span[2]))
            free_ns += now_ns - span[0]
            span = None
        if outputs is not None:
            outputs.samples(samples, start_ns)
            for t_ns, w in sim.take_wrench_changes():
                outputs.wrench(t_ns, w)
        summary.publications += len(samples)
        if bar is not None:
            bar.update(n)
    if span is not None:
        e, h = _invariants(sim)
        summary.energy_drift = max(summary.energy_drift, _relative(e, span[1]))
        summary.momentum_drift = max(summary.momentum_drift, _relative(h, span[2]))
        free_ns += sim.time_ns - span[0]
    summary.wall_s = time.perf_counter() - wall0
    if bar is not None:
        bar.close()
    summary.steps = done
    summary.simulated_s = done * step_ns / 1e9
    summary.q_NB, summary.omega_B = sim.state()
    summary.torque_free_s = free_ns / 1e9
    summary.commands_accepted = sim.counters["commands_accepted"]
    summary.rejected = {k: v for k, v in sim.counters.items() if k.startswith("rejected_")}
    summary.fault = sim.fault
    return summary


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
    parser.add_argument("--csv", help="CSV file to write (t,qw,qx,qy,qz,wx,wy,wz)")
    parser.add_argument("--overwrite", action="store_true", help="replace existing outputs")
    parser.add_argument("--quiet", action="store_true", help="no progress bar, no summary")
    args = parser.parse_args(argv)
    outputs = None
    try:
        check_times(args.duration, args.start_time, bool(args.output))
        check_paths(args)
        config = load_config(args.params_file, args.integrator)
        check_steps(args.duration, args.start_time, config)
        commands, what = (load_commands(args.commands, args.topics, config) if args.commands
                          else ([], ""))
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
        outputs = (Outputs(config, args.output, args.csv, args.overwrite)
                   if (args.output or args.csv) else None)
        if what and not args.quiet:
            print(f"commands: {what}", file=sys.stderr)
        if args.output and start_ns / 1e9 + args.duration > MAX_STAMP_S:
            raise PropagateError(f"the run would end at {start_ns / 1e9 + args.duration:.9g} s "
                                 f"of simulation time, beyond the {MAX_STAMP_S} s a ROS stamp "
                                 "in the bag can hold")
        summary = run(config, commands, args.duration, start_ns, outputs,
                      progress=not args.quiet)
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
    from ..entry import interrupt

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
