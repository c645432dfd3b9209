"""The ROS 2 Simulation Interfaces (``simulation_interfaces`` 1.5.1) for ``clock_mode: master``.

Served under the node's private namespace (``~/…``), as Gazebo serves them under its own:

============================  =====================================  ==========================
name                          type                                   does
============================  =====================================  ==========================
``~/get_simulator_features``  ``srv/GetSimulatorFeatures``           what is supported
``~/get_simulation_state``    ``srv/GetSimulationState``             playing, paused, stopped
``~/set_simulation_state``    ``srv/SetSimulationState``             play, pause, stop (= pause
                                                                     and full reset)
``~/step_simulation``         ``srv/StepSimulation``                 N physics steps while
                                                                     paused; answers when done
``~/simulate_steps``          ``action/SimulateSteps``               the same with feedback and
                                                                     cancel
``~/reset_simulation``        ``srv/ResetSimulation``                state and/or time
``~/get_entities``            ``srv/GetEntities``                    the one spacecraft
``~/get_entity_state``        ``srv/GetEntityState``                 attitude, rate, angular
                                                                     acceleration
``~/set_entity_state``        ``srv/SetEntityState``                 attitude and rate
============================  =====================================  ==========================

The spacecraft is the entity named ``body_frame_id``. ``EntityState.pose.orientation`` is
the attitude body → inertial (x, y, z, w) in ``inertial_frame_id``; ``EntityState.twist``
is expressed in the frame of ``EntityState.header.frame_id`` (the inertial frame when it is
empty; ``body_frame_id`` is accepted too), **not** body axes by default. Rotation only: a
position or linear velocity in a request is ignored (the reply says so), and both read as 0.
A state set is published with the next publication, not at once (that would repeat the
last stamp with other values).

A step request (a StepSimulation call or a SimulateSteps goal) runs in slices of at most
``SLICE_S`` of wall time and gives the executor back between them, so services,
``/diagnostics`` and signals are served while it runs; it answers after all its steps and
their publications. While one runs, the simulation belongs to it: another step request,
SetSimulationState to PLAYING or STOPPED, ResetSimulation and SetEntityState are refused
(reads are served); ``~/reset`` and ``~/pause`` ``false`` interrupt it (it then answers
``RESULT_OPERATION_FAILED``, saying after how many steps), a goal is stopped by its cancel.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Any, Protocol

import regex
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from simulation_interfaces.action import SimulateSteps
from simulation_interfaces.msg import Result, SimulationState, SimulatorFeatures
from simulation_interfaces.srv import (
    GetEntities,
    GetEntityState,
    GetSimulationState,
    GetSimulatorFeatures,
    ResetSimulation,
    SetEntityState,
    SetSimulationState,
    StepSimulation,
)

from ..core import quaternion as quat
from ..core.checks import clip
from ..core.dynamics import make_body_derivative
from . import messages, spinning

if TYPE_CHECKING:
    from ..simulator import Simulator
    from .clock_modes.base import ModeHost

MAX_STEPS_PER_CALL = 1_000_000  # a StepSimulation call cannot be cancelled: the action can
SLICE_S = 0.02  # wall time a step request runs before the executor is served again
FEEDBACK_S = 0.1  # SimulateSteps feedback at most this often (and once per publish period)
# GetEntities filter: the one entity name is matched with the `regex` module (re's syntax)
# within a timeout, so no pattern can hold the executor (catastrophic backtracking), and
# a bounded length keeps its recursive parser within the interpreter's stack.
MAX_FILTER_CHARS = 256
FILTER_TIMEOUT_S = 0.05
FEATURES = (
    SimulatorFeatures.SIMULATION_RESET, SimulatorFeatures.SIMULATION_RESET_TIME,
    SimulatorFeatures.SIMULATION_RESET_STATE, SimulatorFeatures.SIMULATION_STATE_GETTING,
    SimulatorFeatures.SIMULATION_STATE_SETTING, SimulatorFeatures.SIMULATION_STATE_PAUSE,
    SimulatorFeatures.STEP_SIMULATION_SINGLE, SimulatorFeatures.STEP_SIMULATION_MULTIPLE,
    SimulatorFeatures.STEP_SIMULATION_ACTION, SimulatorFeatures.ENTITY_STATE_GETTING,
    SimulatorFeatures.ENTITY_STATE_SETTING,
)


def _result(result: Result, code: int, message: str = "") -> None:
    result.result = code
    result.error_message = message


class _Yield:
    """Awaiting this hands control back to the executor once (rclpy runs coroutines)."""

    def __await__(self):
        yield


class Interrupted(Exception):
    """A running step request was interrupted (``~/reset``, playing)."""


class SteppedClock(Protocol):
    """What these servers ask of the master clock (:class:`.clock_modes.master.ClockMaster`,
    which builds them: this module does not import it)."""

    sim: Simulator
    playing: bool

    def play(self, on: bool) -> None: ...

    def reset(self, keep_state: bool = False) -> str: ...

    def run_steps(self, n: int, final_clock: bool = True) -> list[Any]: ...

    def publish_clock_now(self) -> None: ...


class SimulationControl:
    """Simulation Interfaces servers on top of the master clock."""

    def __init__(self, host: ModeHost, master: SteppedClock) -> None:
        self.host = host
        self.node = node = host.node
        self.master = master
        self.stopped = False  # STOPPED: paused and reset, until played or stepped
        # the running step request: (what, steps done, steps asked), or None
        self.busy: tuple[str, int, int] | None = None
        self.rejected = 0  # requests answered with an error
        self._interrupt: str | None = None
        srv = node.create_service
        srv(GetSimulatorFeatures, "~/get_simulator_features", self._features)
        srv(GetSimulationState, "~/get_simulation_state", self._get_state)
        srv(SetSimulationState, "~/set_simulation_state", self._set_state)
        # its own (reentrant) group: the default group would hold every other callback of
        # the node while the coroutine runs; a second call meanwhile is refused. The
        # EventsExecutor takes no coroutine as a service callback: there it blocks.
        step = self._step_blocking if spinning.executor_name() == "events" else self._step
        srv(StepSimulation, "~/step_simulation", step, callback_group=ReentrantCallbackGroup())
        srv(ResetSimulation, "~/reset_simulation", self._reset)
        srv(GetEntities, "~/get_entities", self._entities)
        srv(GetEntityState, "~/get_entity_state", self._get_entity)
        srv(SetEntityState, "~/set_entity_state", self._set_entity)
        self._action = ActionServer(node, SimulateSteps, "~/simulate_steps", self._simulate,
                                    goal_callback=self._accept_goal,
                                    cancel_callback=lambda _goal: CancelResponse.ACCEPT)

    def _result(self, result: Result, code: int, message: str = "") -> None:
        """Fill ``result``; a refusal is counted (``rejected_sim_requests``) and logged at
        most once a second."""
        _result(result, code, message)
        if code != Result.RESULT_OK:
            self.rejected += 1
            self.host.warn("sim_request", f"simulation request refused: {message}")

    @property
    def entity(self) -> str:
        return self.host.config.body_frame_id

    def state(self) -> int:
        if self.master.playing:
            return SimulationState.STATE_PLAYING
        return SimulationState.STATE_STOPPED if self.stopped else SimulationState.STATE_PAUSED

    # -- simulation state --------------------------------------------------------------
    def _features(self, _req, resp):
        resp.features.features = list(FEATURES)
        resp.features.custom_info = (
            "sdf_rotation_ros attitude_sim: rotational dynamics of one spacecraft (entity "
            f"{self.entity!r}); steps of {self.host.config.step_ns / 1e9:g} s")
        return resp

    def _get_state(self, _req, resp):
        resp.state.state = self.state()
        self._result(resp.result, Result.RESULT_OK)
        return resp

    def _busy_error(self) -> str | None:
        if self.busy is None:
            return None
        what, done, total = self.busy
        return (f"{what} is running ({done} of {total} steps): wait for its answer"
                + (" or cancel the goal" if what == "a SimulateSteps goal" else ""))

    def interrupt(self, why: str) -> None:
        """Stop the running step request, if any, before its next slice."""
        if self.busy is not None:
            self._interrupt = why

    def _set_state(self, req, resp):
        target = req.state.state
        busy = self._busy_error()
        if target == self.state():
            self._result(resp.result, SetSimulationState.Response.ALREADY_IN_TARGET_STATE,
                         "already in that state")
        elif busy is not None and target in (SimulationState.STATE_PLAYING,
                                             SimulationState.STATE_STOPPED):
            self._result(resp.result, SetSimulationState.Response.STATE_TRANSITION_ERROR, busy)
        elif target == SimulationState.STATE_PLAYING:
            self.stopped = False
            self.master.play(True)
            self._result(resp.result, Result.RESULT_OK)
        elif target == SimulationState.STATE_PAUSED:
            self.stopped = False
            self.master.play(False)
            self._result(resp.result, Result.RESULT_OK)
        elif target == SimulationState.STATE_STOPPED:
            self.master.play(False)
            self.master.reset()
            self.stopped = True
            self._result(resp.result, Result.RESULT_OK)
        else:
            self._result(resp.result, SetSimulationState.Response.INCORRECT_TRANSITION,
                         f"state {target} is not supported (playing, paused, stopped are)")
        self.node.get_logger().info(f"simulation state set to {target}: {resp.result.result} "
                                    f"{resp.result.error_message}".rstrip())
        return resp

    # -- stepping ----------------------------------------------------------------------
    def _step_error(self, steps: int) -> str | None:
        busy = self._busy_error()
        if busy is not None:
            return busy
        if self.master.playing:
            return "stepping needs a paused simulation (set it paused first)"
        if steps < 1:
            return "steps must be at least 1"
        return None

    async def _step(self, req, resp):
        error = self._step_error(req.steps)
        if error is not None:  # the standard: stepping while not paused is OPERATION_FAILED
            self._result(resp.result, Result.RESULT_OPERATION_FAILED, error)
        elif req.steps > MAX_STEPS_PER_CALL:
            self._result(resp.result, Result.RESULT_OPERATION_FAILED,
                         f"at most {MAX_STEPS_PER_CALL} steps per call: use ~/simulate_steps")
        else:
            try:
                await self._run("a StepSimulation call", req.steps)
                self._result(resp.result, Result.RESULT_OK)
            except Interrupted as exc:
                self._result(resp.result, Result.RESULT_OPERATION_FAILED, str(exc))
        return resp

    def _step_blocking(self, req, resp):
        """:meth:`_step` run to its end in one callback, not yielding in between."""
        coroutine = self._step(req, resp)
        try:
            while True:
                coroutine.send(None)
        except StopIteration as done:
            return done.value

    def _accept_goal(self, goal) -> GoalResponse:
        error = self._step_error(goal.steps)
        if error is not None:
            self.rejected += 1
            self.host.warn("sim_request", f"SimulateSteps goal rejected: {error}")
            return GoalResponse.REJECT
        # taken at once, so that a second goal sent meanwhile is rejected
        self.busy = ("a SimulateSteps goal", 0, goal.steps)
        return GoalResponse.ACCEPT

    async def _simulate(self, goal_handle):
        result = SimulateSteps.Result()
        total = goal_handle.request.steps
        feedback = SimulateSteps.Feedback()
        spp = self.master.sim.steps_per_publish
        last = [time.monotonic(), 0]  # wall time and steps of the last feedback

        def progress(done: int, final: bool) -> bool:
            now = time.monotonic()
            if final or (now - last[0] >= FEEDBACK_S and done - last[1] >= spp):
                last[:] = now, done
                feedback.completed_steps, feedback.remaining_steps = done, total - done
                goal_handle.publish_feedback(feedback)
            return goal_handle.is_cancel_requested

        try:
            done = await self._run("a SimulateSteps goal", total, progress)
        except Interrupted as exc:
            self._result(result.result, Result.RESULT_OPERATION_FAILED, str(exc))
            goal_handle.abort()
            return result
        if done < total:
            goal_handle.canceled()
            _result(result.result, Result.RESULT_OPERATION_FAILED,  # asked for: not counted
                    f"cancelled after {done} of {total} steps")
            return result
        goal_handle.succeed()
        self._result(result.result, Result.RESULT_OK)
        return result

    async def _run(self, what: str, total: int, progress=None) -> int:
        """``total`` physics steps in slices of ``SLICE_S``, yielding to the executor in
        between; ``progress(done, final)`` after each slice returns True to stop early.
        Publishes ``/clock`` at the time reached; returns the steps done. Raises
        :class:`Interrupted` when :meth:`interrupt` was called meanwhile."""
        self.stopped = False
        master = self.master
        # about 64 steps (whole publish periods) per call, the wall clock read after each
        spp = master.sim.steps_per_publish
        chunk = spp * max(1, 64 // spp)
        done = 0
        self.busy = (what, 0, total)
        try:
            while done < total:
                end = time.monotonic() + SLICE_S
                while done < total:
                    n = min(chunk, total - done)
                    master.run_steps(n, final_clock=False)
                    done += n
                    if time.monotonic() >= end:
                        break
                self.busy = (what, done, total)
                if done >= total or (progress is not None and progress(done, False)):
                    break
                executor = self.node.executor
                if executor is not None:  # its wait returns at once, then resumes this task
                    executor.wake()
                await _Yield()  # serve the other callbacks (and a signal) between slices
                if self._interrupt is not None:
                    raise Interrupted(f"interrupted by {self._interrupt} after {done} of "
                                      f"{total} steps")
            master.publish_clock_now()
            if progress is not None and done >= total:
                progress(done, True)
            return done
        finally:
            self.busy = None
            self._interrupt = None

    def _reset(self, req, resp):
        R = ResetSimulation.Request
        scope = req.scope
        busy = self._busy_error()
        known = R.SCOPE_TIME | R.SCOPE_STATE | R.SCOPE_SPAWNED
        if busy is not None:
            self._result(resp.result, Result.RESULT_INCORRECT_STATE, busy)
            return resp
        if scope != R.SCOPE_ALL and scope & ~known:
            self._result(resp.result, Result.RESULT_OPERATION_FAILED,
                         f"unknown scope {scope}: 0 (default) or 255 (all), or a sum of 1 (time), "
                         "2 (state), 4 (spawned)")
            return resp
        if scope in (R.SCOPE_DEFAULT, R.SCOPE_ALL) or (
                scope & R.SCOPE_TIME and scope & R.SCOPE_STATE):
            self.master.reset()
        elif scope & R.SCOPE_TIME:  # time only: keep the state
            self.master.reset(keep_state=True)
        elif scope & R.SCOPE_STATE:  # state only: time goes on, published from the next step
            self.master.sim.reset()
        # SCOPE_SPAWNED alone: nothing is ever spawned here
        self.master.host.sink.publish_faults()  # a reset clears every fault (faults topic)
        self._result(resp.result, Result.RESULT_OK)
        return resp

    # -- the entity --------------------------------------------------------------------
    def _entities(self, req, resp):
        pattern = req.filters.filter
        if len(pattern) > MAX_FILTER_CHARS:
            self._result(resp.result, Result.RESULT_OPERATION_FAILED,
                         f"filter {clip(pattern)!r} is longer than {MAX_FILTER_CHARS} characters")
            return resp
        try:
            match = not pattern or regex.search(pattern, self.entity,
                                                timeout=FILTER_TIMEOUT_S) is not None
        except TimeoutError:
            self._result(resp.result, Result.RESULT_OPERATION_FAILED,
                         f"filter {clip(pattern)!r} took more than {FILTER_TIMEOUT_S:g} s to match")
            return resp
        except (regex.error, OverflowError, RecursionError, MemoryError, ValueError) as exc:
            self._result(resp.result, Result.RESULT_OPERATION_FAILED,
                         f"bad filter {clip(pattern)!r}: {clip(str(exc), 200)}")
            return resp
        resp.entities = [self.entity] if match else []
        self._result(resp.result, Result.RESULT_OK)
        return resp

    def _check_entity(self, name: str, result: Result) -> bool:
        if name != self.entity:
            self._result(result, Result.RESULT_NOT_FOUND,
                         f"no entity {clip(name)!r}: this simulator has one, {self.entity!r}")
            return False
        return True

    def _get_entity(self, req, resp):
        if not self._check_entity(req.entity, resp.result):
            return resp
        cfg, sim = self.host.config, self.master.sim
        q, w_B = sim.state()
        st = resp.state
        st.header.frame_id = cfg.inertial_frame_id
        messages.set_stamp(st.header.stamp, sim.time_ns)
        o = st.pose.orientation
        o.w, o.x, o.y, o.z = q
        a = st.twist.angular
        a.x, a.y, a.z = quat.rotate_body_to_inertial(q, w_B)
        # d(R w_B)/dt = R dw_B/dt (w × w = 0): the inertial angular acceleration
        wdot_B = make_body_derivative(cfg.inertia)(*q, *w_B, *sim.net_wrench.torque_B)[4:]
        aa = st.acceleration.angular
        aa.x, aa.y, aa.z = quat.rotate_body_to_inertial(q, wdot_B)
        self._result(resp.result, Result.RESULT_OK)
        return resp

    def _set_entity(self, req, resp):
        if not self._check_entity(req.entity, resp.result):
            return resp
        busy = self._busy_error()
        if busy is not None:
            self._result(resp.result, Result.RESULT_INCORRECT_STATE, busy)
            return resp
        cfg, st = self.host.config, req.state
        frame = st.header.frame_id
        if frame not in ("", cfg.inertial_frame_id, cfg.body_frame_id):
            self._result(resp.result, Result.RESULT_OPERATION_FAILED,
                         f"frame {frame[:64]!r} unknown: use '' or {cfg.inertial_frame_id!r} "
                         f"(twist in inertial axes) or {cfg.body_frame_id!r} (body axes)")
            return resp
        o = st.pose.orientation
        try:
            q = quat.normalize((o.w, o.x, o.y, o.z))
        except quat.QuaternionError as exc:
            self._result(resp.result, SetEntityState.Response.INVALID_POSE, f"orientation: {exc}")
            return resp
        a = st.twist.angular
        w = (a.x, a.y, a.z)
        w_B = w if frame == cfg.body_frame_id else quat.rotate_inertial_to_body(q, w)
        try:
            self.master.sim.set_state(q, w_B)
        except ValueError as exc:
            self._result(resp.result, Result.RESULT_OPERATION_FAILED, f"angular velocity: {exc}")
            return resp
        p, v = st.pose.position, st.twist.linear
        ignored = any((p.x, p.y, p.z, v.x, v.y, v.z))
        self._result(resp.result, Result.RESULT_OK,
                     "position and linear velocity ignored: rotation only" if ignored else "")
        self.node.get_logger().info("entity state set: attitude and rate replaced")
        return resp
