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
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING

from rclpy.action import ActionServer, CancelResponse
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

from . import messages
from .core import quaternion as quat
from .core.dynamics import make_body_derivative

if TYPE_CHECKING:
    from .attitude_sim import AttitudeSim
    from .clock_modes.master import ClockMaster

MAX_STEPS_PER_CALL = 1_000_000  # a StepSimulation call blocks the node: longer runs use the action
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


class SimulationControl:
    """Simulation Interfaces servers on top of the master clock."""

    def __init__(self, node: AttitudeSim, master: ClockMaster) -> None:
        self.node = node
        self.master = master
        self.stopped = False  # STOPPED: paused and reset, until played or stepped
        srv = node.create_service
        srv(GetSimulatorFeatures, "~/get_simulator_features", self._features)
        srv(GetSimulationState, "~/get_simulation_state", self._get_state)
        srv(SetSimulationState, "~/set_simulation_state", self._set_state)
        srv(StepSimulation, "~/step_simulation", self._step)
        srv(ResetSimulation, "~/reset_simulation", self._reset)
        srv(GetEntities, "~/get_entities", self._entities)
        srv(GetEntityState, "~/get_entity_state", self._get_entity)
        srv(SetEntityState, "~/set_entity_state", self._set_entity)
        self._action = ActionServer(node, SimulateSteps, "~/simulate_steps", self._simulate,
                                    cancel_callback=lambda _goal: CancelResponse.ACCEPT)

    @property
    def entity(self) -> str:
        return self.node.config.body_frame_id

    def state(self) -> int:
        if self.master.playing:
            return SimulationState.STATE_PLAYING
        return SimulationState.STATE_STOPPED if self.stopped else SimulationState.STATE_PAUSED

    # -- simulation state --------------------------------------------------------------
    def _features(self, _req, resp):
        resp.features.features = list(FEATURES)
        resp.features.custom_info = (
            "sdf_rotation_ros attitude_sim: rotational dynamics of one spacecraft (entity "
            f"{self.entity!r}); steps of {self.node.config.step_ns / 1e9:g} s")
        return resp

    def _get_state(self, _req, resp):
        resp.state.state = self.state()
        _result(resp.result, Result.RESULT_OK)
        return resp

    def _set_state(self, req, resp):
        target = req.state.state
        if target == self.state():
            _result(resp.result, SetSimulationState.Response.ALREADY_IN_TARGET_STATE,
                    "already in that state")
        elif target == SimulationState.STATE_PLAYING:
            self.stopped = False
            self.master.play(True)
            _result(resp.result, Result.RESULT_OK)
        elif target == SimulationState.STATE_PAUSED:
            self.stopped = False
            self.master.play(False)
            _result(resp.result, Result.RESULT_OK)
        elif target == SimulationState.STATE_STOPPED:
            self.master.play(False)
            self.master.reset()
            self.stopped = True
            _result(resp.result, Result.RESULT_OK)
        else:
            _result(resp.result, SetSimulationState.Response.INCORRECT_TRANSITION,
                    f"state {target} is not supported (playing, paused, stopped are)")
        self.node.get_logger().info(f"simulation state set to {target}: {resp.result.result}")
        return resp

    # -- stepping ----------------------------------------------------------------------
    def _step_error(self, steps: int) -> str | None:
        if self.master.playing:
            return "stepping needs a paused simulation (set it paused first)"
        if steps < 1:
            return "steps must be at least 1"
        return None

    def _step(self, req, resp):
        error = self._step_error(req.steps)
        if error is not None:  # the standard: stepping while not paused is OPERATION_FAILED
            _result(resp.result, Result.RESULT_OPERATION_FAILED, error)
        elif req.steps > MAX_STEPS_PER_CALL:
            _result(resp.result, Result.RESULT_OPERATION_FAILED,
                    f"at most {MAX_STEPS_PER_CALL} steps per call: use ~/simulate_steps")
        else:
            self.stopped = False
            self.master.run_steps(req.steps)
            _result(resp.result, Result.RESULT_OK)
        return resp

    async def _simulate(self, goal_handle):
        result = SimulateSteps.Result()
        total = goal_handle.request.steps
        error = self._step_error(total)
        if error is not None:
            _result(result.result, Result.RESULT_OPERATION_FAILED, error)
            goal_handle.abort()
            return result
        self.stopped = False
        chunk = self.master.sim.clocked.steps_per_publish
        feedback = SimulateSteps.Feedback()
        done = 0
        while done < total:
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
                _result(result.result, Result.RESULT_OPERATION_FAILED,
                        f"cancelled after {done} of {total} steps")
                return result
            n = min(chunk, total - done)
            self.master.run_steps(n)
            done += n
            feedback.completed_steps, feedback.remaining_steps = done, total - done
            goal_handle.publish_feedback(feedback)
            await _Yield()  # serve cancel requests and other callbacks between chunks
        goal_handle.succeed()
        _result(result.result, Result.RESULT_OK)
        return result

    def _reset(self, req, resp):
        scope = req.scope
        sim = self.master.sim
        if scope in (ResetSimulation.Request.SCOPE_DEFAULT, ResetSimulation.Request.SCOPE_ALL) or (
                scope & ResetSimulation.Request.SCOPE_TIME
                and scope & ResetSimulation.Request.SCOPE_STATE):
            self.master.reset()
        elif scope & ResetSimulation.Request.SCOPE_TIME:  # time only: keep the state
            q, w = sim.state()
            self.master.reset()
            sim.set_state(q, w)
        elif scope & ResetSimulation.Request.SCOPE_STATE:  # state only: time goes on
            sim.reset()
        # SCOPE_SPAWNED alone: nothing is ever spawned here
        _result(resp.result, Result.RESULT_OK)
        return resp

    # -- the entity --------------------------------------------------------------------
    def _entities(self, req, resp):
        pattern = req.filters.filter
        try:
            match = not pattern or re.search(pattern, self.entity) is not None
        except re.error as exc:
            _result(resp.result, Result.RESULT_OPERATION_FAILED, f"bad filter: {exc}")
            return resp
        resp.entities = [self.entity] if match else []
        _result(resp.result, Result.RESULT_OK)
        return resp

    def _check_entity(self, name: str, result: Result) -> bool:
        if name != self.entity:
            _result(result, Result.RESULT_NOT_FOUND,
                    f"no entity {name[:64]!r}: this simulator has one, {self.entity!r}")
            return False
        return True

    def _get_entity(self, req, resp):
        if not self._check_entity(req.entity, resp.result):
            return resp
        cfg, sim = self.node.config, self.master.sim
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
        _result(resp.result, Result.RESULT_OK)
        return resp

    def _set_entity(self, req, resp):
        if not self._check_entity(req.entity, resp.result):
            return resp
        cfg, st = self.node.config, req.state
        frame = st.header.frame_id
        if frame not in ("", cfg.inertial_frame_id, cfg.body_frame_id):
            _result(resp.result, Result.RESULT_OPERATION_FAILED,
                    f"frame {frame[:64]!r} unknown: use '' or {cfg.inertial_frame_id!r} "
                    f"(twist in inertial axes) or {cfg.body_frame_id!r} (body axes)")
            return resp
        o = st.pose.orientation
        try:
            q = quat.normalize((o.w, o.x, o.y, o.z))
        except quat.QuaternionError as exc:
            _result(resp.result, SetEntityState.Response.INVALID_POSE, f"orientation: {exc}")
            return resp
        a = st.twist.angular
        w = (a.x, a.y, a.z)
        w_B = w if frame == cfg.body_frame_id else quat.rotate_inertial_to_body(q, w)
        try:
            self.master.sim.set_state(q, w_B)
        except ValueError as exc:
            _result(resp.result, Result.RESULT_OPERATION_FAILED, f"angular velocity: {exc}")
            return resp
        p, v = st.pose.position, st.twist.linear
        ignored = any((p.x, p.y, p.z, v.x, v.y, v.z))
        _result(resp.result, Result.RESULT_OK,
                "position and linear velocity ignored: rotation only" if ignored else "")
        self.node.get_logger().info("entity state set: attitude and rate replaced")
        return resp
