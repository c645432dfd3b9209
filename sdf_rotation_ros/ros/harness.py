"""A test-harness client for ``attitude_sim`` in ``clock_mode: master``, started paused.

Flight-software tests drive the simulator in lockstep with it::

    harness = Harness("/attitude_sim")            # waits for services and topic matches
    harness.command(torque=(0.0, 0.0, 0.8))       # returns once the node has the command
    states = harness.step(100)                    # the 10 states published in those steps

Calls return when what they ask for is done, with no sleeps:

- :meth:`Harness.step` ``n`` physics steps through ``~/step_simulation``; returns the
  states the node published in them (stamps in ``(t, t + n·dt]``, t the simulation time
  before the call), after both their ``pose`` and ``twist`` have arrived.
- :meth:`Harness.command` publishes a ``WrenchStamped`` stamped with the simulation time
  reached (or the given one) and returns once **the node has taken it**: DDS has
  acknowledged it (reliable, ``wait_for_all_acked``: it is in the node's reader; the
  harness connects only once the simulator's own subscription matched, see
  :func:`simulator_subscribed`), then
  one round trip to the node's ``~/get_simulation_state``. The node's executor takes what
  is ready at the start of a wait round, one message per subscription, before it waits
  again (:func:`sdf_rotation_ros.ros.spinning.run`); the command was ready before that
  request was sent, so it is taken in the round that answers the request or earlier, and
  any later request (a step) finds it in the simulator. With ``command_timing: stamp`` a
  command stamped at the time reached acts from the next step; with ``receipt`` too
  (master mode takes the time reached as receipt time). Taken means accepted or
  rejected: a rejected one is counted in the node's diagnostics (``net_wrench`` shows
  what acts). This holds for commands sent through the harness, one at a time; commands
  other publishers send meanwhile take their own rounds. The acknowledgement costs about
  5-7 ms (Fast DDS answers a writer's heartbeat after a 5 ms response delay): a command
  costs about as much as 10 step calls. :meth:`Harness.wheel_command` (``wheels/command``)
  and :meth:`Harness.magnetorquer_command` (``magnetorquers/command``) return the same way.
- :meth:`Harness.set_state`, :meth:`Harness.reset`, :meth:`Harness.play` through the
  Simulation Interfaces; :meth:`Harness.call` for any other service.

Why not ``rclpy.spin_until_future_complete``: in rclpy 7.1 it adds a done callback to the
future on every spin and leaves tasks in the executor, so each call costs more than the
last (4 ms mean over calls 1-100, 60 ms over calls 901-1000 in the issue's measurement).
The harness uses no executor: a call sends its request and waits on a wait set of its
own holding only its client (as ``rclpy.wait_for_message`` waits on one subscription),
then takes the states the call published in one pass, so it wakes once per call and
nothing accumulates from call to call (``test/test_harness.py`` checks it over 2000
calls; the usual way left 389 tasks in its executor after 240 calls in
``bench/sim_control.py``). Its node serves only the harness: give other entities a node
and executor of their own.

The harness needs an initialised rclpy context (``rclpy.init()``) and, as every process
of this package, ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and the node's
``ROS_DOMAIN_ID`` set before rclpy is imported. It is not thread-safe: call it from one
thread, and let one client step the simulator at a time: the harness counts the time it
stepped to (another client's steps are seen only after :meth:`Harness.sync`,
:meth:`Harness.reset` or :meth:`Harness.play`). Quaternions are **w, x, y, z** (scalar
first, body → inertial) as in the core; ``omega_B`` is in body axes [rad/s]; times are
integer ns of simulation time.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rcl_interfaces.srv import GetParameters
from rclpy.context import Context
from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from simulation_interfaces.msg import EntityState, Result, SimulationState
from simulation_interfaces.srv import (
    GetEntityState,
    GetSimulationState,
    ResetSimulation,
    SetEntityState,
    SetSimulationState,
    StepSimulation,
)

from ..config import PARAMETERS, SimConfig, build_config, named_specs
from ..core import quaternion as quat
from . import messages, spinning

DEFAULT_TIMEOUT_S = 20.0  # connecting, and each call: a loaded machine, never a hang
WAIT_S = 0.1  # the longest one wait blocks before the predicate and deadline are looked at
POLL_S = 0.01  # discovery (matches, servers) polled this often when there is nothing to wait on
# A read-only query unanswered this long is sent again: a request sent just after the server
# matched can have its answer dropped while the server's reply writer has not yet matched
# this client's reader (seen once in CI: get_parameters unanswered for 20 s).
RESEND_S = 2.0
# The node's pose/twist writers keep the last 10 (attitude_sim.STATE_DEPTH): one request
# publishes at most 9 (10 with a pending start-time publication), so a lost sample is
# still in the writer's history for DDS to resend.
MAX_PUBLICATIONS_PER_CALL = 9
MAX_STEPS_PER_CALL = 1_000_000  # the node's limit (sim_control.MAX_STEPS_PER_CALL)
# Received states: deep enough for the publications of a call and any stray ones.
STATE_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
COMMAND_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE)


def _unused(_msg: Any) -> None:
    """Subscription callback never called: the harness takes its messages itself."""


def simulator_subscribed(node: Node, pub: Any, sim: str) -> bool:
    """Whether ``pub`` (a command publisher of ``node``) reaches the simulator of full name
    ``sim``: its command subscriptions are on its input node (``<name>_commands``, same
    namespace). A count > 0 alone is not enough: another subscriber (a recorder) makes
    it, and the first command is then acknowledged by that one alone."""
    ns, name = sim.rsplit("/", 1)
    want = (name + spinning.INPUT_NODE_SUFFIX, ns or "/")
    return pub.get_subscription_count() > 0 and any(
        (i.node_name, i.node_namespace) == want
        for i in node.get_subscriptions_info_by_topic(pub.topic_name))


class HarnessError(RuntimeError):
    """The simulator refused a request, did not answer in time, or lost a publication."""


@dataclass(frozen=True)
class State:
    """One publication: stamp [ns of simulation time], ``q_NB`` (w, x, y, z, body →
    inertial), ``omega_B`` [rad/s, body frame]."""

    stamp_ns: int
    q_NB: quat.Quat
    omega_B: quat.Vec3


class Harness:
    """Client of one paused ``attitude_sim`` master: step, set state, reset, command."""

    def __init__(self, sim: str = "/attitude_sim", *, states: bool = True,
                 wrench_topic: str | None = None,
                 name: str | None = None, context: Context | None = None,
                 timeout_s: float = DEFAULT_TIMEOUT_S) -> None:
        """Connect to the node of full name ``sim`` (``/attitude_sim``, ``/sat1/attitude_sim``).

        Creates a node of its own (``name``, default ``sim_harness_<pid>``), reads the
        simulator's parameters, waits until its services answer and its ``pose``,
        ``twist`` (with ``states``) and command topic (``wrench_topic``, default its first
        ``wrench_topics``) are matched, pauses the simulation if it plays, and reads the
        time reached. ``HarnessError`` if it is not a master or does not come up within
        ``timeout_s``. Without ``states`` it does not subscribe to pose and twist (step
        calls then return no states and cost the node less).
        """
        if not sim.startswith("/"):
            sim = "/" + sim
        self.sim = sim
        self.timeout_s = timeout_s
        # without states nothing subscribes to pose/twist: each step call then costs the
        # node no publication to this client (bench/sim_control.py part 4)
        self.states = states
        self.calls = 0  # service round trips so far
        self.waits = 0  # waits on the wait set so far
        self.resends = 0  # read-only requests sent again (RESEND_S)
        self.node = Node(name or f"sim_harness_{os.getpid()}", context=context,
                         start_parameter_services=False, enable_rosout=False)
        try:
            self._connect(wrench_topic)
        except BaseException:
            self.close()
            raise

    def _connect(self, wrench_topic: str | None) -> None:
        node, sim = self.node, self.sim
        ns = sim.rsplit("/", 1)[0]  # the simulator's namespace ('' at the root)
        self._clients: dict[str, Any] = {}
        self._poses: dict[int, quat.Quat] = {}  # stamp -> q_NB (w, x, y, z)
        self._twists: dict[int, quat.Vec3] = {}  # stamp -> omega_B
        # taken by _wait, never by an executor: the callbacks are not used; taken
        # serialized and decoded in place: building the Python messages cost the client
        # 0.2 ms per step call, as much again as the round trip
        self._subs: tuple[tuple[Any, dict, Callable[[bytes], tuple[int, Any]]], ...] = ()
        if self.states:
            self._subs = (
                (node.create_subscription(PoseStamped, f"{ns}/pose", _unused, STATE_QOS),
                 self._poses, messages.pose_from_cdr),
                (node.create_subscription(TwistStamped, f"{ns}/twist", _unused, STATE_QOS),
                 self._twists, messages.twist_from_cdr))
        self._wait_set = _rclpy.WaitSet(len(self._subs), 0, 0, 1, 0, 0,
                                        node.context.handle)
        self._floor_ns = -1  # states at or before this stamp are not kept
        self._since_ns = 0  # nor states published (source timestamp) before this wall time
        self.config = self._read_config()
        if self.config.clock_mode != "master":
            raise HarnessError(f"{sim} runs clock_mode {self.config.clock_mode!r}: the "
                               "harness steps a 'master' (start it with -p clock_mode:=master "
                               "-p start_paused:=true)")
        topic = wrench_topic or self.config.wrench_topics[0]
        self._wrench_pub = node.create_publisher(
            WrenchStamped, topic if topic.startswith("/") else f"{ns}/{topic}", COMMAND_QOS)
        for srv_type, srv in ((GetSimulationState, "get_simulation_state"),
                              (SetSimulationState, "set_simulation_state"),
                              (StepSimulation, "step_simulation"),
                              (ResetSimulation, "reset_simulation"),
                              (GetEntityState, "get_entity_state"),
                              (SetEntityState, "set_entity_state")):
            self._client(srv_type, f"{sim}/{srv}")
        self._wheel_pub = None
        command_pubs = [self._wrench_pub]
        if self.config.wheels:
            self._wheel_pub = node.create_publisher(JointState, f"{ns}/wheels/command",
                                                    COMMAND_QOS)
            command_pubs.append(self._wheel_pub)
        self._torquer_pub = None
        if self.config.magnetorquers:
            self._torquer_pub = node.create_publisher(
                JointState, f"{ns}/magnetorquers/command", COMMAND_QOS)
            command_pubs.append(self._torquer_pub)
        topics = ", ".join([f"{ns}/pose", f"{ns}/twist"] * self.states
                           + [p.topic_name for p in command_pubs])
        self._wait(lambda: (all(sub.get_publisher_count() > 0 for sub, _, _ in self._subs)
                            and all(simulator_subscribed(node, p, sim) for p in command_pubs)),
                   f"{topics} to match")
        self.play(False)  # and reads the time reached

    # -- the machinery ------------------------------------------------------------------
    def _wait(self, done: Callable[[], bool], what: str,
              pending: tuple[Any, set[int], list[Any]] | None = None,
              resend: Callable[[], None] | None = None) -> None:
        """Wait until ``done()``: on ``pending`` (a client, the sequence numbers of its
        requests and a list for the response) when given, else on the harness's
        subscriptions, taking what arrives; ``HarnessError`` after ``timeout_s``.
        ``resend`` is called every :data:`RESEND_S` while ``pending`` has no answer.

        A call waits on its client alone: the states it publishes are taken after its
        answer (:meth:`step`), in one pass, instead of one wake-up per message."""
        deadline = time.monotonic() + self.timeout_s
        next_send = time.monotonic() + RESEND_S
        ws = self._wait_set
        while not done():
            now = time.monotonic()
            left = deadline - now
            if left <= 0:
                raise HarnessError(f"timed out after {self.timeout_s:g} s waiting for {what}")
            if resend is not None and now >= next_send:
                resend()
                self.resends += 1
                next_send = now + RESEND_S
            if pending is None and not self._subs:
                time.sleep(POLL_S)  # only discovery to wait for: nothing to wait on
                continue
            ws.clear_entities()
            if pending is None:
                for sub, _, _ in self._subs:
                    ws.add_subscription(sub.handle)
            else:
                ws.add_client(pending[0].handle)
            ws.wait(int(min(left, WAIT_S) * 1e9))
            self.waits += 1
            if pending is None:
                self._take_ready(ws.get_ready_entities("subscription"))
            elif pending[0].handle.pointer in ws.get_ready_entities("client"):
                client, seq, box = pending
                with client.handle:
                    header, response = client.handle.take_response(client.srv_type.Response)
                if header is not None and header.request_id.sequence_number in seq and not box:
                    box.append(response)  # others: answers to requests that timed out

    def _take_ready(self, ready: Any = None) -> None:
        """Take the messages of the subscriptions in ``ready`` (pointers), or of all:
        each kept by stamp when stamped after the floor and published (DDS source
        timestamp, the system clock this host shares) since the current call began."""
        for sub, into, decode in self._subs:
            if ready is not None and sub.handle.pointer not in ready:
                continue
            while True:
                with sub.handle:
                    taken = sub.handle.take_message(sub.msg_type, True)
                if taken is None:
                    break
                stamp, value = decode(taken[0])
                if stamp > self._floor_ns and taken[1]["source_timestamp"] >= self._since_ns:
                    into[stamp] = value

    def _client(self, srv_type: Any, srv_name: str) -> Any:
        """A client for ``srv_name``, created once, ready (the server matched)."""
        client = self._clients.get(srv_name)
        if client is None:
            client = self.node.create_client(srv_type, srv_name)
            self._clients[srv_name] = client
            self._wait(client.service_is_ready, f"service {srv_name}")
        return client

    def call(self, srv_type: Any, srv_name: str, request: Any, query: bool = False) -> Any:
        """One round trip to ``srv_name``; the response (``HarnessError`` on timeout).

        ``query``: the service only reads (parameters, state), so an unanswered request is
        sent again every :data:`RESEND_S` and the first answer to any of them is taken."""
        client = self._client(srv_type, srv_name)
        seqs: set[int] = set()
        box: list[Any] = []

        def send() -> None:
            with client.handle:
                seqs.add(client.handle.send_request(request))

        send()
        self._wait(lambda: bool(box), f"the answer of {srv_name}", (client, seqs, box),
                   resend=send if query else None)
        self.calls += 1
        return box[0]

    def _call_ok(self, srv_type: Any, name: str, request: Any, ok: Sequence[int] = (),
                 query: bool = False) -> Any:
        """A Simulation Interfaces call whose ``result`` must be OK (or in ``ok``)."""
        response = self.call(srv_type, f"{self.sim}/{name}", request, query)
        result = response.result
        if result.result != Result.RESULT_OK and result.result not in ok:
            raise HarnessError(f"{self.sim}/{name} refused ({result.result}): "
                               f"{result.error_message}")
        return response

    def _read_config(self) -> SimConfig:
        """The simulator's configuration, from its parameters, through ``build_config``."""
        srv = f"{self.sim}/get_parameters"

        def get(names: list[str]) -> dict[str, Any]:
            response = self.call(GetParameters, srv, GetParameters.Request(names=names),
                                 query=True)
            return {n: parameter_value_to_python(v)
                    for n, v in zip(names, response.values, strict=True)}

        values = get([spec.name for spec in PARAMETERS])
        named = [spec.name for spec in named_specs(values)]  # points and devices
        if named:
            values.update(get(named))
        return build_config({k: v for k, v in values.items() if v is not None})

    def sync(self) -> None:
        """Read the simulation time reached from the node (``GetEntityState``'s stamp):
        after another client has stepped it."""
        response = self._call_ok(GetEntityState, "get_entity_state",
                                 GetEntityState.Request(entity=self.config.body_frame_id),
                                 query=True)
        self.time_ns = messages.stamp_to_ns(response.state.header.stamp)
        self._forget(self.time_ns)

    def _forget(self, t_ns: int) -> None:
        """Drop received states stamped at or before ``t_ns``."""
        self._floor_ns = t_ns
        for kept in (self._poses, self._twists):
            for stamp in [s for s in kept if s <= t_ns]:
                del kept[stamp]

    # -- the simulator ------------------------------------------------------------------
    @property
    def step_ns(self) -> int:
        """One physics step [ns]."""
        return self.config.step_ns

    def step(self, n: int = 1, states: bool | None = None) -> list[State]:
        """``n`` physics steps (paused); the states published in them, oldest first.

        Returns once the steps have run and (``states``, by default the harness's) the
        ``pose`` and ``twist`` of every publication stamped in ``(t, t + n·dt]`` have
        arrived; ``HarnessError`` if the node refuses, does not answer, or one is lost.
        With ``states`` the steps go in requests of at most 9 publication periods (what
        the node's writers keep for a resend); without, in requests of up to 10⁶ steps.
        """
        if n < 1:
            raise ValueError(f"steps must be at least 1, not {n}")
        if states is None:
            states = self.states
        elif states and not self.states:
            raise ValueError("this harness was made with states=False: it receives none")
        cfg = self.config
        publish_ns = cfg.step_ns * cfg.steps_per_publish
        t0 = self.time_ns
        chunk = (MAX_PUBLICATIONS_PER_CALL * cfg.steps_per_publish if states
                 else MAX_STEPS_PER_CALL)
        if states:
            # What is queued now was published before this call: states of another
            # client's steps, or of a timeline a reset has left (same stamps, other
            # states). Drop it, and what is still in flight from before this instant.
            self._take_ready()
            self._poses.clear()
            self._twists.clear()
            self._since_ns = time.time_ns()
        done = 0
        while done < n:
            m = min(chunk, n - done)
            self._call_ok(StepSimulation, "step_simulation", StepSimulation.Request(steps=m))
            done += m
            self.time_ns = t_end = t0 + done * cfg.step_ns
            if states:
                self._take_ready()
                last = t_end - (t_end - cfg.start_time_ns) % publish_ns  # last stamp due
                if last > t_end - m * cfg.step_ns:
                    self._wait(lambda s=last: s in self._poses and s in self._twists,
                               f"the pose and twist stamped {last / 1e9:.9f} s")
        if not states:
            self._forget(self.time_ns)
            return []
        first = t0 + publish_ns - (t0 - cfg.start_time_ns) % publish_ns
        stamps = range(first, self.time_ns + 1, publish_ns)
        # One writer each, reliable, in order: once the last has arrived, a gap is lost.
        lost = [s for s in stamps if s not in self._poses or s not in self._twists]
        if lost:
            self._forget(self.time_ns)
            raise HarnessError(f"{len(lost)} of {len(stamps)} publications lost (first "
                               f"{lost[0] / 1e9:.9f} s): the node's writers keep 10")
        out = [State(s, self._poses[s], self._twists[s]) for s in stamps]
        self._forget(self.time_ns)
        return out

    def command(self, force: Sequence[float] = (0.0, 0.0, 0.0),
                torque: Sequence[float] = (0.0, 0.0, 0.0), frame_id: str = "",
                stamp_ns: int | None = None) -> None:
        """Send one wrench command (``force`` [N], ``torque`` [N m] in ``frame_id``: an
        application point, or '' for body axes at the CoM), stamped ``stamp_ns`` (default:
        the time reached, so it acts from the next step); returns once the node has taken
        it (see the module's docstring)."""
        t_ns = self.time_ns if stamp_ns is None else int(stamp_ns)
        self._wrench_pub.publish(messages.make_wrench(t_ns, frame_id, force, torque))
        if not self._wrench_pub.wait_for_all_acked(Duration(seconds=self.timeout_s)):
            raise HarnessError(f"{self._wrench_pub.topic_name}: the command was not "
                               f"acknowledged within {self.timeout_s:g} s")
        self.call(GetSimulationState, f"{self.sim}/get_simulation_state",
                  GetSimulationState.Request(), query=True)

    def wheel_command(self, torques_Nm: dict[str, float], stamp_ns: int | None = None
                      ) -> None:
        """Send motor torques [N m] for some wheels (``{name: torque}``) on
        ``wheels/command``, stamped ``stamp_ns`` (default: the time reached); returns once
        the node has taken them, as :meth:`command`."""
        if self._wheel_pub is None:
            raise HarnessError("the node has no wheels (wheel_names is empty)")
        self._joint_command(self._wheel_pub, torques_Nm, stamp_ns)

    def magnetorquer_command(self, dipoles_Am2: dict[str, float], stamp_ns: int | None = None
                             ) -> None:
        """Send dipoles [A m²] for some magnetorquers (``{name: dipole}``) on
        ``magnetorquers/command``, as :meth:`wheel_command`."""
        if self._torquer_pub is None:
            raise HarnessError("the node has no magnetorquers (magnetorquer_names is empty)")
        self._joint_command(self._torquer_pub, dipoles_Am2, stamp_ns)

    def _joint_command(self, pub: Any, efforts: dict[str, float], stamp_ns: int | None
                       ) -> None:
        t_ns = self.time_ns if stamp_ns is None else int(stamp_ns)
        msg = JointState(name=list(efforts), effort=[float(v) for v in efforts.values()])
        messages.set_stamp(msg.header.stamp, t_ns)
        pub.publish(msg)
        if not pub.wait_for_all_acked(Duration(seconds=self.timeout_s)):
            raise HarnessError(f"{pub.topic_name}: the command was not "
                               f"acknowledged within {self.timeout_s:g} s")
        self.call(GetSimulationState, f"{self.sim}/get_simulation_state",
                  GetSimulationState.Request(), query=True)

    def set_state(self, q_NB: Sequence[float], omega_B: Sequence[float]) -> None:
        """Attitude ``q_NB`` (w, x, y, z, body → inertial; the node normalises it) and
        ``omega_B`` [rad/s, body axes], from the next step (``SetEntityState``)."""
        req = SetEntityState.Request(entity=self.config.body_frame_id)
        req.state = EntityState()
        req.state.header.frame_id = self.config.body_frame_id  # twist in body axes
        o = req.state.pose.orientation
        o.w, o.x, o.y, o.z = (float(x) for x in q_NB)
        a = req.state.twist.angular
        a.x, a.y, a.z = (float(x) for x in omega_B)
        self._call_ok(SetEntityState, "set_entity_state", req)

    def state(self) -> State:
        """The state now (``GetEntityState``; its twist is in inertial axes, turned back)."""
        st = self._call_ok(GetEntityState, "get_entity_state",
                           GetEntityState.Request(entity=self.config.body_frame_id),
                           query=True).state
        o, a = st.pose.orientation, st.twist.angular
        q = (o.w, o.x, o.y, o.z)
        return State(messages.stamp_to_ns(st.header.stamp), q,
                     quat.rotate_inertial_to_body(q, (a.x, a.y, a.z)))

    def reset(self) -> None:
        """Initial state, no commands, time back to ``start_time`` (``ResetSimulation``)."""
        self._call_ok(ResetSimulation, "reset_simulation", ResetSimulation.Request(
            scope=ResetSimulation.Request.SCOPE_DEFAULT))
        self.sync()

    def play(self, on: bool = True) -> None:
        """Let simulation time run at the node's ``real_time_factor`` (``on``) or pause it;
        paused, the harness reads the time reached."""
        req = SetSimulationState.Request()
        req.state.state = SimulationState.STATE_PLAYING if on else SimulationState.STATE_PAUSED
        self._call_ok(SetSimulationState, "set_simulation_state", req,
                      ok=(SetSimulationState.Response.ALREADY_IN_TARGET_STATE,))
        if not on:
            self.sync()

    def close(self) -> None:
        """Destroy the harness's node (the rclpy context stays); again: nothing."""
        if self.node is not None:
            self.node.destroy_node()
            self.node = None

    def __enter__(self) -> Harness:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()


def attitude_sim_executable() -> str:
    """The node's executable for a client that starts it: beside this Python
    (``.venv/bin/attitude_sim``), else the sourced ROS install's
    (``<prefix>/lib/sdf_rotation_ros/attitude_sim``, ament index); SystemExit otherwise."""
    here = Path(sys.executable).with_name("attitude_sim")
    if here.exists():
        return str(here)
    try:
        from ament_index_python.packages import get_package_prefix

        exe = Path(get_package_prefix("sdf_rotation_ros")) / "lib" / "sdf_rotation_ros"
        if (exe / "attitude_sim").exists():
            return str(exe / "attitude_sim")
    except (ImportError, LookupError, ValueError):
        pass
    raise SystemExit("attitude_sim not found: run this with .venv/bin/python (scripts/"
                     "setup_env.sh makes it), or source the ROS install (install/setup.bash)")
