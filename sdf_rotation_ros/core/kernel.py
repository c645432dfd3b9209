"""Batch propagator for Monte Carlo campaigns (issue 14): many runs integrated together,
with held external torques, reaction wheels and the gravity gradient of a circular orbit.

Pure numpy here (no ROS, no numba import at module level); :mod:`.kernel_numba` compiles
the per-step formulas of :mod:`.formulas` (the one source the single-body propagators
compile too) when numba is installed; this module runs them on (N,) arrays. Both follow
the single-body paths operation for operation, so that they agree with the
:class:`~sdf_rotation_ros.simulator.Simulator` to rounding:

- with wheels or gravity gradient: the fused RK4 step of
  :class:`~.gyrostat.GyrostatPropagator` (body frame, full tensor; the wheels through their
  momentum ``h_w``, their speeds in closed form per run of constant motor torques, the
  motor limits and the speed-limit cut at the start of every step, the gravity gradient at
  every stage at its stage time ``t_s = steps · dt``);
- with neither: the plain :class:`~.propagator.Propagator` (RK4 in the principal axes of
  :class:`~.dynamics.RigidBody`, the torque as ``u = I_P⁻¹ tau_P``).

Times are step indices (step ``j`` starts at ``j · dt`` after the epoch); quaternions are
scalar first ``q_NB`` (w, x, y, z), body → inertial; rates [rad/s] in the body frame.
The arrays come from validated configurations and command schedules through
:mod:`sdf_rotation_ros.batch_runs` (``batch_model``, ``initial_state``, ``held_inputs``),
which stands outside the core because it builds on the configuration and the Simulator.
A step the state envelope (``max_angular_velocity``) refuses stops that run where it is
(:attr:`BatchResult.fault_step`), as the Simulator's integration stops.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import formulas
from .compiled import rebind
from .dynamics import RigidBody
from .inertia import Inertia

FloatArray = np.ndarray
SOURCES = ("gravity_gradient",)  # the disturbance torques the kernel implements


# -- the per-step formulas: core.formulas, on (N,) arrays for the numpy backend ------------
# (the numba backend, kernel_numba, compiles the same functions; both give the single-body
# code's bits, numpy's vectorised sin/cos aside)

_F = rebind(formulas, ("orbit_positions", "to_body", "gravity_gradient_torque",
                       "magnetic_torque", "gyro_rates", "gyro_step", "principal_rates",
                       "rigid_step"),
            {"cos": np.cos, "sin": np.sin, "sqrt": np.sqrt})
_gyro_step = _F.gyro_step
_orbit_positions = _F.orbit_positions
_rigid_step = _F.rigid_step
_ZERO3 = (0.0, 0.0, 0.0)  # no magnetorquers in the batch (the dipole and B_N unread)


# -- the batch's description ------------------------------------------------------------

@dataclass(frozen=True)
class BatchModel:
    """Per-run physical parameters, leading dimension N (runs); W wheels per run.

    ``gyrostat`` False: the runs step as the plain rigid body (no wheels, no disturbance
    torque), in principal axes; True: as :class:`~.gyrostat.GyrostatPropagator`. The
    derived arrays (``iw_inv_B``, ``wheel_inertia_B``, ``q_BP``, ``moments_P``) are
    computed from the others, as the single-body classes compute them.
    """

    inertia_B: np.ndarray  # (N, 3, 3) kg m², body frame, about the CoM
    wheel_axes_B: np.ndarray  # (N, W, 3) unit spin axes, body frame
    wheel_J: np.ndarray  # (N, W) spin inertia kg m²
    wheel_max_torque: np.ndarray  # (N, W) N m (inf: none)
    wheel_max_speed: np.ndarray  # (N, W) rad/s, 0 = none
    wheel_viscous: np.ndarray  # (N, W) N m s (the kernel runs only 0)
    wheel_coulomb: np.ndarray  # (N, W) N m (the kernel runs only 0)
    gravity_gradient: np.ndarray  # (N,) bool: the circular orbit's gravity gradient acts
    gg_k: np.ndarray  # (N,) 3 n² [1/s²]
    gg_n: np.ndarray  # (N,) mean motion [rad/s]
    gg_u0: np.ndarray  # (N,) argument of latitude at t_s = 0 [rad]
    gg_P: np.ndarray  # (N, 3) unit position at u = 0, inertial
    gg_Q: np.ndarray  # (N, 3) unit velocity direction at u = 0, inertial
    max_angular_velocity: np.ndarray  # (N,) rad/s (inf: none)
    gyrostat: bool
    dt: float  # s, shared
    integrator: str = "rk4"
    iw_inv_B: np.ndarray = field(init=False, repr=False)  # (N, 3, 3) (I_B − Σ J a aᵀ)⁻¹
    wheel_inertia_B: np.ndarray = field(init=False, repr=False)  # (N, 3, 3) Σ J a aᵀ
    q_BP: np.ndarray = field(init=False, repr=False)  # (N, 4) principal → body (rigid)
    diagonal: np.ndarray = field(init=False, repr=False)  # (N,) bool: P is B (rigid)
    moments_P: np.ndarray = field(init=False, repr=False)  # (N, 3) kg m² (rigid)

    def __post_init__(self) -> None:
        if self.integrator != "rk4":
            raise ValueError(f"the batch kernel runs only the rk4 integrator, not "
                             f"{self.integrator!r}")
        if np.any(self.wheel_viscous != 0.0) or np.any(self.wheel_coulomb != 0.0):
            raise ValueError("the batch kernel does not run wheel friction "
                             "(viscous_friction / coulomb_friction)")
        if not self.gyrostat and (self.wheel_J.shape[1] or np.any(self.gravity_gradient)):
            raise ValueError("a rigid-body batch has no wheels and no gravity gradient")
        n, nw = self.wheel_J.shape
        iw_inv = np.empty((n, 3, 3))
        a_sum = np.zeros((n, 3, 3))
        q_bp = np.zeros((n, 4))
        q_bp[:, 0] = 1.0
        diagonal = np.ones(n, dtype=bool)
        moments = np.empty((n, 3))
        for k in range(n):
            inertia = Inertia.from_matrix(self.inertia_B[k])
            # as Gyrostat and GyrostatPropagator build them
            i_w = np.array(inertia.matrix, dtype=float)
            a = np.zeros((3, 3))
            for w in range(nw):
                ax, j = self.wheel_axes_B[k, w], float(self.wheel_J[k, w])
                i_w -= j * np.outer(ax, ax)
                a += j * np.outer(ax, ax)
            if self.gyrostat:
                iw_inv[k] = np.array(tuple(tuple(float(v) for v in row)
                                           for row in np.linalg.inv(i_w)))
            a_sum[k] = a
            if not self.gyrostat:
                body = RigidBody(inertia)
                moments[k] = body.moments_P
                if body.q_BP is not None:
                    diagonal[k] = False
                    q_bp[k] = body.q_BP
        object.__setattr__(self, "iw_inv_B", iw_inv)
        object.__setattr__(self, "wheel_inertia_B", a_sum)
        object.__setattr__(self, "q_BP", q_bp)
        object.__setattr__(self, "diagonal", diagonal)
        object.__setattr__(self, "moments_P", moments)

    @property
    def n_runs(self) -> int:
        return self.inertia_B.shape[0]

    @property
    def n_wheels(self) -> int:
        return self.wheel_J.shape[1]


@dataclass(frozen=True)
class BatchInputs:
    """Held inputs per run, as events (what the command schedule resolves to)."""

    event_step: np.ndarray  # (N, E) int64: step from which event e's values hold (sorted,
    #                          padded with a value >= n_steps); event 0 at step 0
    torque_B: np.ndarray  # (N, E, 3) net external torque, body frame, about the CoM [N m]
    motor_Nm: np.ndarray  # (N, E, W) commanded motor torque per wheel [N m] (before limits)
    rejected: np.ndarray | None = None  # (N,) commands the Simulator rejected (skipped)


@dataclass(frozen=True)
class BatchResult:
    """Final states and samples of a batch (scalar-first ``q_NB``, body rates [rad/s],
    wheel speeds relative to the body [rad/s])."""

    q_NB: np.ndarray  # (N, 4) final
    omega_B: np.ndarray  # (N, 3) final
    wheel_speed: np.ndarray  # (N, W) final
    sample_steps: np.ndarray  # (S,) step indices of the samples (0 included)
    q_samples: np.ndarray  # (N, S, 4)
    omega_samples: np.ndarray  # (N, S, 3)
    wheel_speed_samples: np.ndarray  # (N, S, W)
    fault_step: np.ndarray  # (N,) int64: step the state envelope refused (-1: none)
    speed_limited: np.ndarray  # (N, W) steps whose motor torque the speed limit cut
    backend: str  # "numba" or "numpy"


def compiled_available() -> bool:
    """True when numba can be imported (the compiled backend)."""
    try:
        import numba  # noqa: F401
    except ImportError:
        return False
    return True


# -- running ----------------------------------------------------------------------------

def _check_inputs(model: BatchModel, q0_NB, omega0_B, wheel_speed0, inputs: BatchInputs,
                  n_steps: int, sample_every: int):
    n, nw = model.n_runs, model.n_wheels
    q0 = np.array(q0_NB, dtype=float).reshape(-1, 4)
    w0 = np.array(omega0_B, dtype=float).reshape(-1, 3)
    s0 = (np.array(wheel_speed0, dtype=float).reshape(n, nw)
          if nw and wheel_speed0 is not None else np.zeros((n, nw)))
    if q0.shape[0] != n or w0.shape[0] != n:
        raise ValueError(f"q0_NB and omega0_B need {n} rows (one per run)")
    if not (np.all(np.isfinite(q0)) and np.all(np.isfinite(w0)) and np.all(np.isfinite(s0))):
        raise ValueError("the initial state is not finite")
    from . import quaternion as quat

    q0 = np.array([quat.normalize(row) for row in q0.tolist()])  # as the propagators do
    ev = np.asarray(inputs.event_step, dtype=np.int64)
    if ev.ndim != 2 or ev.shape[0] != n or ev.shape[1] < 1 or np.any(ev[:, 0] != 0):
        raise ValueError("event_step must be (N, E) with event 0 at step 0")
    if np.any(np.diff(ev, axis=1) < 0):
        raise ValueError("event_step must be sorted per run")
    tau = np.asarray(inputs.torque_B, dtype=float).reshape(n, ev.shape[1], 3)
    mot = np.asarray(inputs.motor_Nm, dtype=float).reshape(n, ev.shape[1], nw)
    if not (np.all(np.isfinite(tau)) and np.all(np.isfinite(mot))):
        raise ValueError("the held torques or motor torques are not finite")
    if n_steps < 0 or sample_every < 0:
        raise ValueError("n_steps and sample_every must be >= 0")
    # a padding column beyond every step: the kernels look one event ahead
    ev = np.concatenate([ev, np.full((n, 1), n_steps + 1, dtype=np.int64)], axis=1)
    ev = np.minimum(ev, n_steps + 1)
    tau = np.concatenate([tau, tau[:, -1:]], axis=1)
    mot = np.concatenate([mot, mot[:, -1:]], axis=1)
    return q0, w0, s0, ev, np.ascontiguousarray(tau), np.ascontiguousarray(mot)


def sample_steps_of(n_steps: int, sample_every: int) -> np.ndarray:
    """Step indices sampled every ``sample_every`` steps, 0 included (none for 0)."""
    if sample_every <= 0:
        return np.zeros(0, dtype=np.int64)
    return np.arange(0, n_steps + 1, sample_every, dtype=np.int64)


def run_batch(model: BatchModel, q0_NB, omega0_B, wheel_speed0, inputs: BatchInputs,
              n_steps: int, sample_every: int = 0, backend: str = "auto") -> BatchResult:
    """Integrate every run ``n_steps`` steps of ``model.dt`` with its held inputs.

    ``backend``: "numba" (compiled, ``ImportError`` without numba), "numpy" or "auto"
    (numba when installed). ``q0_NB`` (N, 4) scalar first, ``omega0_B`` (N, 3) [rad/s],
    ``wheel_speed0`` (N, W) [rad/s] (None: at rest). Samples every ``sample_every`` steps
    (0: none).
    """
    if backend not in ("auto", "numba", "numpy"):
        raise ValueError(f"unknown backend {backend!r} (known: auto, numba, numpy)")
    if backend == "auto":
        backend = "numba" if compiled_available() else "numpy"
    n_steps, sample_every = int(n_steps), int(sample_every)
    q0, w0, s0, ev, tau, mot = _check_inputs(model, q0_NB, omega0_B, wheel_speed0, inputs,
                                             n_steps, sample_every)
    steps = sample_steps_of(n_steps, sample_every)
    n, nw, ns = model.n_runs, model.n_wheels, len(steps)
    limit_sq = model.max_angular_velocity * model.max_angular_velocity
    se = int(sample_every)
    if backend == "numba":
        from . import kernel_numba as impl
    else:
        impl = None
    if not model.gyrostat:
        y0 = _to_internal(model, q0, w0)
        u = _inputs_principal(model, tau)
        k = _euler_coefficients(model.moments_P)
        ys = np.zeros((n, ns, 7))
        fault = np.full(n, -1, dtype=np.int64)
        y = y0.copy()
        if impl is not None:
            impl.run_rigid(y, ev, u, k, limit_sq, model.dt, n_steps, se, ys, fault)
        else:
            _numpy_rigid(y, ev, u, k, limit_sq, model.dt, n_steps, se, ys, fault)
        q, w = _from_internal(model, y[:, :4], y[:, 4:])
        qs, ws = _from_internal(model, ys[..., :4], ys[..., 4:])
        # the Propagator's state is the one given until a step moves it
        same = np.all(ys == y0[:, None, :], axis=2)
        qs[same] = np.broadcast_to(q0[:, None], qs.shape)[same]
        ws[same] = np.broadcast_to(w0[:, None], ws.shape)[same]
        moved = np.any(y != y0, axis=1)
        q[~moved], w[~moved] = q0[~moved], w0[~moved]
        return BatchResult(q, w, np.zeros((n, 0)), steps, qs, ws, np.zeros((n, ns, 0)),
                           fault, np.zeros((n, 0), dtype=np.int64), backend)
    hw0 = np.zeros((n, 3))
    for i in range(nw):  # Gyrostat.momentum_B((0, 0, 0), speeds)
        hw0 = hw0 + (model.wheel_J[:, i] * s0[:, i])[:, None] * model.wheel_axes_B[:, i]
    max_speed = np.where(model.wheel_max_speed > 0.0, model.wheel_max_speed, np.inf)
    state = np.concatenate([q0, w0, hw0], axis=1)
    speeds = s0.copy()
    qs, ws, ss = np.zeros((n, ns, 4)), np.zeros((n, ns, 3)), np.zeros((n, ns, nw))
    fault = np.full(n, -1, dtype=np.int64)
    limited = np.zeros((n, nw), dtype=np.int64)
    gg = np.column_stack([model.gg_k, model.gg_n, model.gg_u0, model.gg_P, model.gg_Q])
    args = (state, speeds, ev, tau, mot, model.inertia_B.reshape(n, 9),
            model.iw_inv_B.reshape(n, 9), model.wheel_inertia_B.reshape(n, 9),
            np.ascontiguousarray(model.wheel_axes_B), model.wheel_J, model.wheel_max_torque,
            max_speed, model.gravity_gradient, gg, limit_sq, model.dt, n_steps, se,
            qs, ws, ss, fault, limited)
    if impl is not None:
        impl.run_gyro(*args)
    else:
        _numpy_gyro(*args)
    return BatchResult(state[:, :4].copy(), state[:, 4:7].copy(), speeds, steps, qs, ws, ss,
                       fault, limited, backend)


# -- the rigid body's principal axes (RigidBody's conversions, vectorised) ------------------

def _mul(a, b):
    """Hamilton product of (..., 4) arrays (:func:`.quaternion.multiply`'s order)."""
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _rotate(q, v):
    """``q ⊗ (0, v) ⊗ q*`` (:func:`.quaternion.rotate_body_to_inertial`'s order)."""
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    vx, vy, vz = v[..., 0], v[..., 1], v[..., 2]
    tx = 2.0 * (y * vz - z * vy)
    ty = 2.0 * (z * vx - x * vz)
    tz = 2.0 * (x * vy - y * vx)
    return np.stack([vx + w * tx + (y * tz - z * ty), vy + w * ty + (z * tx - x * tz),
                     vz + w * tz + (x * ty - y * tx)], axis=-1)


def _conj(q):
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def _expand(model: BatchModel, a: np.ndarray, extra: int) -> tuple[np.ndarray, np.ndarray]:
    shape = (a.shape[0], *((1,) * extra), 4)
    return model.q_BP.reshape(shape), model.diagonal.reshape((*shape[:-1], 1))


def _to_internal(model: BatchModel, q: np.ndarray, w: np.ndarray) -> np.ndarray:
    q_bp, diag = _expand(model, q, 0)
    qi = np.where(diag, q, _mul(q, q_bp))
    wi = np.where(diag, w, _rotate(_conj(q_bp), w))
    return np.concatenate([qi, wi], axis=1)


def _from_internal(model: BatchModel, q: np.ndarray, w: np.ndarray):
    q_bp, diag = _expand(model, q, q.ndim - 2)
    return (np.where(diag, q, _mul(q, _conj(q_bp))), np.where(diag, w, _rotate(q_bp, w)))


def _inputs_principal(model: BatchModel, tau: np.ndarray) -> np.ndarray:
    """``u = I_P⁻¹ tau_P`` (N, E, 3) [rad/s²] of the events' torques."""
    q_bp, diag = _expand(model, tau, 1)
    tau_p = np.where(diag, tau, _rotate(_conj(np.broadcast_to(q_bp, (*tau.shape[:2], 4))),
                                        tau))
    return np.ascontiguousarray(tau_p / model.moments_P[:, None, :])


def _euler_coefficients(moments: np.ndarray) -> np.ndarray:
    i1, i2, i3 = moments[:, 0], moments[:, 1], moments[:, 2]
    return np.column_stack([(i2 - i3) / i1, (i3 - i1) / i2, (i1 - i2) / i3])


# -- the numpy backend: the same steps vectorised over the runs ----------------------------

def _advance_events(ev: np.ndarray, rows: np.ndarray, e: np.ndarray, j: int):
    """Move each run's event index ``e`` (in place) past the events acting at or before
    step ``j``, one event a round; yields each round's runs that moved (numpy backend)."""
    while True:
        adv = ev[rows, e + 1] <= j
        if not adv.any():
            return
        e[adv] += 1
        yield adv


def _numpy_rigid(y, ev, u, k, limit_sq, dt, n_steps, se, ys, fault) -> None:
    n = y.shape[0]
    rows = np.arange(n)
    e = np.zeros(n, dtype=np.int64)
    h2, h6 = 0.5 * dt, dt / 6.0
    alive = np.ones(n, dtype=bool)
    k1, k2, k3 = k[:, 0], k[:, 1], k[:, 2]
    st = [y[:, i].copy() for i in range(7)]
    cur = u[:, 0].copy()
    change_steps = set(np.unique(ev[:, 1:]).tolist())
    si = 0
    for j in range(n_steps):
        if se and j % se == 0:
            ys[:, si] = np.column_stack(st)
            si += 1
        if j in change_steps:
            for _ in _advance_events(ev, rows, e, j):
                pass
            cur = u[rows, e]
        nxt = _rigid_step(*st, cur[:, 0], cur[:, 1], cur[:, 2], k1, k2, k3, dt, h2, h6)
        ok = nxt[4] * nxt[4] + nxt[5] * nxt[5] + nxt[6] * nxt[6] <= limit_sq
        if not np.all(ok | ~alive):
            new = alive & ~ok
            fault[new] = j
            alive &= ok
        if alive.all():
            st = list(nxt)
        else:
            st = [np.where(alive, a, b) for a, b in zip(nxt, st, strict=True)]
    if se and n_steps % se == 0:
        ys[:, si] = np.column_stack(st)
    y[:] = np.column_stack(st)


def _numpy_gyro(state, speeds, ev, tau, mot, mi, mk, ma, axes, J, max_torque,
                max_speed, has_gg, gg, limit_sq, dt, n_steps, se, qs, ws, ss, fault,
                limited) -> None:
    n, nw = speeds.shape
    rows = np.arange(n)
    h2, h6 = 0.5 * dt, dt / 6.0
    It, Kt, At = tuple(mi.T), tuple(mk.T), tuple(ma.T)
    any_gg = bool(has_gg.any())
    kg = np.where(has_gg, gg[:, 0], 0.0)
    gn, gu0 = gg[:, 1], gg[:, 2]
    px, py, pz, qx_, qy_, qz_ = (gg[:, 3 + i] for i in range(6))
    qw, qx, qy, qz, wx, wy, wz, hx, hy, hz = (state[:, i].copy() for i in range(10))
    S0 = speeds.copy()  # the wheels' base speeds; the run on top
    e = np.zeros(n, dtype=np.int64)
    t0 = np.zeros((n, 3))
    commanded = np.zeros((n, nw))
    clipped = np.zeros((n, nw))
    watch = np.zeros((n, nw), dtype=bool)
    u = np.zeros((n, nw))
    acc = np.zeros((n, nw))
    has_u = np.ones(n, dtype=bool)
    g = np.zeros((n, 3))
    m = np.zeros(n, dtype=np.int64)
    w0 = np.column_stack([wx, wy, wz])
    dws = np.zeros((n, 3))
    sss = np.zeros((n, 3))
    alive = np.ones(n, dtype=bool)
    ax_, ay_, az_ = axes[..., 0], axes[..., 1], axes[..., 2]

    def wheel_speeds():
        s = S0 + (m * dt)[:, None] * acc - (ax_ * (wx - w0[:, 0])[:, None]
                                           + ay_ * (wy - w0[:, 1])[:, None]
                                           + az_ * (wz - w0[:, 2])[:, None])
        return np.where((has_u & (m > 0))[:, None], s, S0)

    def g_of(uu):
        gx = gy = gz = np.zeros(n)
        for i in range(nw):
            gx = gx + uu[:, i] * ax_[:, i]
            gy = gy + uu[:, i] * ay_[:, i]
            gz = gz + uu[:, i] * az_[:, i]
        return np.column_stack([gx, gy, gz])

    def apply(adv):  # event e of the rows adv: the Simulator's set_torque / set_motor_commands
        nonlocal t0, S0, commanded, clipped, watch, u, acc, g, has_u, m, w0, dws, sss
        t0 = np.where(adv[:, None], tau[rows, e], t0)
        new_m = mot[rows, e]
        chg = adv & np.any(new_m != commanded, axis=1)
        if not chg.any():
            return
        S0 = np.where(chg[:, None], wheel_speeds(), S0)  # the run committed
        commanded = np.where(chg[:, None], new_m, commanded)
        cl = np.where(np.abs(commanded) > max_torque, np.copysign(max_torque, commanded),
                      commanded)
        clipped = np.where(chg[:, None], cl, clipped)
        watch = (clipped != 0.0) & (max_speed < np.inf)
        wa = watch.any(axis=1)
        plain = chg & ~wa
        u = np.where(plain[:, None], clipped, u)
        acc = np.where(plain[:, None], clipped / J, acc)
        g = np.where(plain[:, None], g_of(clipped), g)
        has_u = np.where(chg, ~wa, has_u)
        m = np.where(chg, 0, m)
        w0 = np.where(chg[:, None], np.column_stack([wx, wy, wz]), w0)
        dws = np.where(chg[:, None], 0.0, dws)
        sss = np.where(chg[:, None], 0.0, sss)

    apply(np.ones(n, dtype=bool))  # event 0 (no change to the state at step 0)
    change_steps = set(np.unique(ev[:, 1:]).tolist())
    si = 0
    for j in range(n_steps):
        if se and j % se == 0:
            qs[:, si] = np.column_stack([qw, qx, qy, qz])
            ws[:, si] = np.column_stack([wx, wy, wz])
            ss[:, si] = wheel_speeds()
            si += 1
        if j in change_steps:
            for adv in _advance_events(ev, rows, e, j):
                apply(adv)
        decide = (~has_u | watch.any(axis=1)) & alive
        if decide.any():
            s = np.where(has_u[:, None], wheel_speeds(), S0)
            cut = watch & (np.abs(s) >= max_speed) & (clipped * s > 0.0)
            u_new = np.where(cut, 0.0, clipped)
            limited += (cut & decide[:, None]).astype(np.int64)
            chg = decide & (~has_u | np.any(u_new != u, axis=1))
            if chg.any():
                mat = chg & has_u
                S0 = np.where(mat[:, None], wheel_speeds(), S0)
                m = np.where(chg, 0, m)
                w0 = np.where(chg[:, None], np.column_stack([wx, wy, wz]), w0)
                dws = np.where(chg[:, None], 0.0, dws)
                sss = np.where(chg[:, None], 0.0, sss)
                u = np.where(chg[:, None], u_new, u)
                acc = np.where(chg[:, None], u_new / J, acc)
                g = np.where(chg[:, None], g_of(u_new), g)
                has_u = has_u | chg
        tb = (t0[:, 0] - g[:, 0], t0[:, 1] - g[:, 1], t0[:, 2] - g[:, 2])
        if any_gg:
            r1, r2, r4 = _orbit_positions(j * dt, dt, h2, gn, gu0, px, py, pz, qx_, qy_, qz_)
        else:
            r1 = r2 = r4 = (0.0, 0.0, 0.0)
        (nqw, nqx, nqy, nqz, nwx, nwy, nwz, nhx, nhy, nhz, sx_, sy_, sz_) = _gyro_step(
            qw, qx, qy, qz, wx, wy, wz, hx, hy, hz, r1, r2, r4, any_gg, It, Kt, At, tb, kg,
            (g[:, 0], g[:, 1], g[:, 2]), dt, h2, h6, False, _ZERO3, _ZERO3)
        ok = nwx * nwx + nwy * nwy + nwz * nwz <= limit_sq
        if not np.all(ok | ~alive):
            fault[alive & ~ok] = j
            alive &= ok
        go = alive
        dws = np.where(go[:, None], dws + np.column_stack([wx - w0[:, 0], wy - w0[:, 1],
                                                           wz - w0[:, 2]]), dws)
        sss = np.where(go[:, None], sss + np.column_stack([sx_, sy_, sz_]), sss)
        m = np.where(go, m + 1, m)
        inv = 1.0 / np.sqrt(nqw * nqw + nqx * nqx + nqy * nqy + nqz * nqz)
        new = (nqw * inv, nqx * inv, nqy * inv, nqz * inv, nwx, nwy, nwz, nhx, nhy, nhz)
        old = (qw, qx, qy, qz, wx, wy, wz, hx, hy, hz)
        if go.all():
            qw, qx, qy, qz, wx, wy, wz, hx, hy, hz = new
        else:
            (qw, qx, qy, qz, wx, wy, wz, hx, hy, hz) = (np.where(go, a, b) for a, b in
                                                        zip(new, old, strict=True))
    fin = wheel_speeds()
    if se and n_steps % se == 0:
        qs[:, si] = np.column_stack([qw, qx, qy, qz])
        ws[:, si] = np.column_stack([wx, wy, wz])
        ss[:, si] = fin
    state[:] = np.column_stack([qw, qx, qy, qz, wx, wy, wz, hx, hy, hz])
    speeds[:] = fin


def momentum_N(model: BatchModel, q_NB: np.ndarray, omega_B: np.ndarray,
               wheel_speed: np.ndarray) -> np.ndarray:
    """Total angular momentum ``R_NB (I_B ω + Σ J_i Omega_i a_i)`` [N m s], inertial:
    (N, 3) from final states, (N, S, 3) from samples."""
    extra = (1,) * (np.ndim(omega_B) - 2)
    h = np.einsum("nij,n...j->n...i", model.inertia_B, omega_B)
    j = model.wheel_J.reshape(model.n_runs, *extra, model.n_wheels)
    h = h + np.einsum("n...w,nwi->n...i", j * wheel_speed, model.wheel_axes_B)
    return _rotate(q_NB, h)


__all__ = ["BatchInputs", "BatchModel", "BatchResult", "compiled_available", "momentum_N",
           "run_batch", "sample_steps_of"]

