"""Flight-software control laws with magnetorquers: pure functions and small state
machines, numpy only (no ROS, no sockets, no import of this package), so that the same
code runs over the CCSDS/UDP bus and in-process (``examples/magnetic_closed_loop.py``).

Frames and units: body frame B, SI (tesla, A m², rad/s, N m s); a magnetorquer dipole
``m_B`` gives the torque ``m_B × B_B``.

- :class:`BdotDetumbler`: B-dot with a duty cycle. The torquers are on for ``on_s`` of
  every ``period_s``; the magnetometer is read in the off window (no torquer field in
  it); ``Ḃ_B ≈ (B_k − B_{k−1}) / period_s`` from successive off-window samples, and
  ``m_i = −m_max,i sign(Ḃ_i)`` (bang-bang; Stickler & Alfriend 1976, Avanzini &
  Giulietti 2012, J. Guid. Control Dyn. 35(4)) or the proportional law
  ``m = −k Ḃ / |B|²`` saturated per axis.
- :func:`coarse_sun_vector`: the Sun direction from six cosine sensors on ±X, ±Y, ±Z.
- :class:`SunAcquisition`: spin-stabilised magnetic Sun pointing: spin about the panel
  normal +X (rate damping towards ``ω_s x̂``) plus a precession torque normal to the spin
  axis that turns it onto the Sun, realised by ``m = B × τ / |B|²`` (the torque ``m × B``
  is τ's part normal to B: the cross-product law, Wisniewski 1996, "Satellite attitude
  control using only electromagnetic actuation", Aalborg Univ., ch. 6; spin-axis
  precession as in Wertz 1978, "Spacecraft Attitude Determination and Control",
  §18.3 / §19). In eclipse (no sensor lit) the Sun term is dropped and the spin is kept
  from the gyro alone: the spin axis is inertially stiff and coasts, then reacquires.
- :func:`unloading_dipole`: momentum unloading ``m = k (h_w × B) / |B|²``, which gives
  ``τ = −k h_w⊥`` (the wheels' momentum normal to B decays at the rate k), saturated.
- :class:`WheelPd`: a quaternion PD on reaction wheels (as examples/fsw_ccsds_pd.py).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def saturate(m: np.ndarray, m_max: np.ndarray) -> np.ndarray:
    """``m`` scaled down (direction kept) so that no axis exceeds ``m_max`` [A m²]."""
    ratio = float(np.max(np.abs(m) / m_max))
    return m / ratio if ratio > 1.0 else m


# -- B-dot detumbling --------------------------------------------------------------------
class BdotDetumbler:
    """Duty-cycled B-dot. Call :meth:`measure` with each magnetometer sample taken in an
    off window (``t`` [s], ``b_B`` [T]); :meth:`dipole` gives the dipole to hold at ``t``
    (zero in the off window)."""

    def __init__(self, m_max: Sequence[float], period_s: float = 1.0, on_s: float = 0.8,
                 mode: str = "bang", gain: float = 0.0) -> None:
        if mode not in ("bang", "proportional"):
            raise ValueError(f"mode: 'bang' or 'proportional', got {mode!r}")
        if not 0.0 < on_s < period_s:
            raise ValueError("on_s: needs 0 < on_s < period_s")
        self.m_max = np.asarray(m_max, float)
        self.period_s, self.on_s, self.mode, self.gain = period_s, on_s, mode, gain
        self.last: tuple[float, np.ndarray] | None = None
        self.command = np.zeros(3)
        self.b_dot = np.zeros(3)

    def in_off_window(self, t: float) -> bool:
        """Whether ``t`` [s] is in the torquers' off window (the last ``period − on``)."""
        return (t % self.period_s) >= self.on_s - 1e-9

    def measure(self, t: float, b_B: Sequence[float]) -> None:
        """An off-window sample: updates Ḃ and the dipole for the next on window."""
        b = np.asarray(b_B, float)
        if self.last is not None and t - self.last[0] > 0.5 * self.period_s:
            self.b_dot = (b - self.last[1]) / (t - self.last[0])
            if self.mode == "bang":
                self.command = -self.m_max * np.sign(self.b_dot)
            else:
                self.command = saturate(-self.gain * self.b_dot / float(b @ b), self.m_max)
        self.last = (t, b)

    def dipole(self, t: float) -> np.ndarray:
        """The dipole [A m²] to hold from ``t`` on (zero in the off window)."""
        return np.zeros(3) if self.in_off_window(t) else self.command


# -- Sun acquisition ---------------------------------------------------------------------
CSS_NORMALS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1],
                        [0, 0, -1]], float)  # +X, −X, +Y, −Y, +Z, −Z (body)


def coarse_sun_vector(outputs: Sequence[float], normals: np.ndarray = CSS_NORMALS,
                      threshold: float = 0.05) -> np.ndarray | None:
    """Unit Sun direction (body) from cosine sensors with outward ``normals`` (k, 3),
    outputs normalised to 1 at normal incidence: ``Σ o_i n_i`` (exact for opposite
    pairs with 90° half-cone fields of view); None when the sum is below ``threshold``
    (eclipse)."""
    v = np.asarray(outputs, float) @ normals
    n = float(np.linalg.norm(v))
    return v / n if n > threshold else None


class SunAcquisition:
    """Spin-stabilised magnetic Sun pointing of the +X panel (see the module docstring).

    ``inertia`` [kg m²] (3, 3), ``spin_rate`` ω_s [rad/s] about +X, gains ``k_sun``,
    ``k_spin`` [1/s], ``m_max`` [A m²] per axis. The torque::

        τ = −k_spin I (ω − ω_s x̂) + k_sun h_s c x̂ × (ŝ × x̂),   h_s = I_xx ω_s

    the first term spins the body up about +X and damps every other rate (nutation)
    with the time constant 1/k_spin on each axis; the second is normal to the spin
    momentum ≈ h_s x̂ and turns it towards the Sun ŝ (precession at ≈ k_sun sin θ),
    weighted by ``c = clip(ω_x / ω_s, 0, 1)``: no precession before the spin is there.
    In eclipse (ŝ None) only the first: the spin axis coasts, inertially stiff."""

    def __init__(self, inertia: np.ndarray, m_max: Sequence[float], spin_rate: float,
                 k_sun: float, k_spin: float) -> None:
        self.inertia = np.asarray(inertia, float)
        self.m_max = np.asarray(m_max, float)
        self.spin_rate = spin_rate
        self.h_spin = float(self.inertia[0, 0]) * spin_rate
        self.k_sun, self.k_spin = k_sun, k_spin

    def torque(self, omega_B: Sequence[float], sun_B: np.ndarray | None) -> np.ndarray:
        """The wanted torque [N m] (body) for the gyro rate and the Sun vector (None:
        eclipse, spin kept only)."""
        x = np.array([1.0, 0.0, 0.0])
        tau = -self.k_spin * (self.inertia @ (np.asarray(omega_B, float) - self.spin_rate * x))
        if sun_B is not None:  # precession, as strong as the spin about +X is built up
            spin = min(max(float(omega_B[0]) / self.spin_rate, 0.0), 1.0)
            tau += (self.k_sun * self.h_spin * spin
                    * np.cross(x, np.cross(np.asarray(sun_B, float), x)))
        return tau

    def dipole(self, omega_B: Sequence[float], sun_B: np.ndarray | None,
               b_B: Sequence[float]) -> np.ndarray:
        """The dipole [A m²] for the torque closest to :meth:`torque` in angular
        acceleration (:func:`weighted_dipole`), saturated."""
        return saturate(weighted_dipole(self.torque(omega_B, sun_B), b_B, self.inertia),
                        self.m_max)


def weighted_dipole(tau_B: np.ndarray, b_B: Sequence[float], inertia: np.ndarray
                    ) -> np.ndarray:
    """``m`` [A m²] whose torque ``m × B`` (always normal to B) is the one closest to
    ``tau_B`` in angular acceleration: minimising ``|I⁻¹ (m × B − τ)|`` over the plane
    normal to b̂ gives ``τ' = τ − (τ·b̂) I² b̂ / (b̂ᵀ I² b̂)`` and ``m = B × τ' / |B|²``.
    With ``I`` ∝ identity it is the plain cross-product law ``m = B × τ / |B|²``; with
    a small minor inertia (a 3U's long axis) it keeps the part of τ the field cannot
    give out of that axis, where it would spin the body up about it."""
    b = np.asarray(b_B, float)
    bb = float(b @ b)
    u = b / math.sqrt(bb)
    i2u = inertia @ (inertia @ u)
    tau = tau_B - float(tau_B @ u) * i2u / float(u @ i2u)
    return np.cross(b, tau) / bb


# -- momentum unloading ------------------------------------------------------------------
def unloading_dipole(h_w_B: Sequence[float], b_B: Sequence[float], gain: float,
                     m_max: Sequence[float]) -> np.ndarray:
    """``m = k (h_w × B) / |B|²`` [A m²], saturated per axis; torque ``−k h_w⊥`` [N m]."""
    b = np.asarray(b_B, float)
    return saturate(gain * np.cross(np.asarray(h_w_B, float), b) / float(b @ b),
                    np.asarray(m_max, float))


# -- quaternions (scalar first, body -> inertial) and the wheel PD -------------------------
def qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a ⊗ b``."""
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw])


def qconj(q: np.ndarray) -> np.ndarray:
    """The conjugate (inverse rotation)."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


def qangle(a: np.ndarray, b: np.ndarray) -> float:
    """Rotation angle [rad] between two attitudes (q and −q the same)."""
    d = qmul(qconj(a), b)
    return 2.0 * math.atan2(float(np.linalg.norm(d[1:])), abs(float(d[0])))


class WheelPd:
    """Quaternion PD on reaction wheels: ``τ = −I (kp e + kd (ω − ω_ref))`` with
    ``e = 2 vec(q_ref* ⊗ q)`` (shortest way), plus the gyroscopic term ``ω × H``;
    motor torques ``u = −A⁺ τ`` (A: the wheel axes as columns), scaled so none exceeds
    ``max_torque`` [N m]."""

    def __init__(self, inertia: np.ndarray, axes_B: np.ndarray, spin_inertias: Sequence[float],
                 bandwidth: float = 0.12, damping: float = 0.9,
                 max_torque: float = 0.002) -> None:
        self.inertia = np.asarray(inertia, float)
        self.axes = np.asarray(axes_B, float)  # 3 x n
        self.J = np.asarray(spin_inertias, float)
        self.A_pinv = np.linalg.pinv(self.axes)
        self.kp, self.kd = bandwidth ** 2, 2.0 * damping * bandwidth
        self.max_torque = max_torque

    def wheel_momentum_B(self, speeds: Sequence[float]) -> np.ndarray:
        """``h_w = Σ J_i Ω_i a_i`` [N m s], body."""
        return self.axes @ (self.J * np.asarray(speeds, float))

    def motor_torques(self, q: np.ndarray, omega: np.ndarray, q_ref: np.ndarray,
                      omega_ref: np.ndarray, speeds: Sequence[float],
                      feedforward_B: np.ndarray | None = None) -> np.ndarray:
        """Motor torques [N m] per wheel for the estimate ``q``, ``omega`` [rad/s] and the
        reference ``q_ref``, ``omega_ref`` (body axes)."""
        q_err = qmul(qconj(q_ref), q)
        e = 2.0 * q_err[1:] * (1.0 if q_err[0] >= 0.0 else -1.0)
        tau = -self.inertia @ (self.kp * e + self.kd * (omega - omega_ref))
        tau += np.cross(omega, self.inertia @ omega + self.wheel_momentum_B(speeds))
        if feedforward_B is not None:
            tau -= feedforward_B
        u = -self.A_pinv @ tau
        peak = float(np.max(np.abs(u)))
        return u * (self.max_torque / peak) if peak > self.max_torque else u
