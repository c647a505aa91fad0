"""The low-level joint servo between two control steps (one physics substep at a time), as a
compiled kernel and its plain numpy reference (tested equal, bit for bit).

Substep ``s`` (``0 <= s < substeps``, timestep ``h``) of a control period whose commanded
velocity ramps from ``prev`` to ``prev + accel substeps h`` (first-order hold), from the state
``(q, qdot)`` at the substep's start ``t_s``:

* ``v_start = prev + accel s h`` and ``v_end = prev + accel (s + 1) h`` (rad/s): the reference
  velocity at ``t_s`` and over the substep (MuJoCo's Euler and implicit integrators move the
  joint by ``h qdot(t_s + h)``, and the ramp's feed-forward ``M accel`` raises ``qdot`` by
  ``accel h`` per substep, so a joint tracking the ramp has ``qdot = v_start`` at ``t_s`` and
  ``v_end`` after the step);
* the reference at ``t_s``, ``x = q_ref`` clipped to ``q +- MAX_REFERENCE_LEAD`` (anti-windup)
  and to the joint range ``[lo, hi]`` (rad), drives the force on the state at ``t_s``;
* the actuator input of joint ``i`` by kind: position servo ``ctrl = x + ff v_end`` (force
  ``kp (ctrl - q) - kv qdot(t_s + h)``, the velocity term implicit), velocity servo
  ``ctrl = v_end``, motor ``ctrl = kp (x - q) + kd (v_start - qdot)`` (explicit);
* ``q_ref = x + v_end h``: the reference at ``t_s + h``;
* ``qfrc_applied = (qfrc_bias + tau_arm) powered`` on the arm's dofs (gravity and Coriolis
  compensation plus the ramp's inertial torque; 0 for a free-swinging joint).

A joint on its reference therefore stays on it (``q = q_ref``, ``qdot = v_start`` at every
substep, up to the uncompensated passive forces and the inertia frozen at the period's
start): a constant commanded velocity is tracked with no lead or lag, and a ramp from rest
never overshoots its command. (Until 2026-12 the reference was advanced by ``v_mid h`` before
the force was computed against the start-of-substep ``q``, so ``q`` ran one substep, ``v h``,
ahead of it in steady state, and reaching that from rest overshot the command by 8 % on
planar3r_hold under a 0.05 rad/s cap.)

See :mod:`ftcontrol.sim.simulation` for the model of the low-level controller.

Stiff servos under MuJoCo's default integrator (:func:`implicit_servo_damping`): the
semi-implicit Euler integrator treats a joint's ``damping`` implicitly but an actuator's
velocity gain (a position servo's ``kv``, a velocity servo's gain) explicitly, so the
velocity update is stable only while ``h lambda_max(M^-1 B) < 2`` (``B``: the actuators'
velocity gains on the dofs, ``M`` the joint-space inertia, ``h`` the timestep). Stiff
servos on a light or strongly coupled dof (a mobile base with ``kv`` in the thousands under
an arm, whose wrist has ``M_ii`` of 0.05 kg m^2) exceed it and the accelerations grow by a
factor ``|1 - h lambda|`` per step until MuJoCo reports "Nan, Inf or huge value in QACC".
The servo therefore realises each such actuator's velocity term as joint damping of the
simulation's own copy of the model (same force ``-kv qdot`` in continuous time, integrated
implicitly: stable for any gain), and its velocity feed-forward ``kv qdot_cmd`` through the
control input as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from ftcontrol.core.fast import njit

__all__ = ["ServoBuffers", "implicit_servo_damping", "servo_substep", "servo_substep_reference"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]


@dataclass(frozen=True)
class ServoBuffers:
    """Views on one ``MjData``'s arrays (fixed for its lifetime) and the arm's constant
    index and gain arrays, gathered once per run so that a substep allocates nothing.

    ``kind[i]``: 0 position servo, 1 velocity servo, 2 motor; ``act_ids[i]``: joint ``i``'s
    actuator; ``ff[i]``: a position servo's ``kv / kp`` (s)."""

    qpos: FloatArray
    qvel: FloatArray
    ctrl: FloatArray
    qfrc_applied: FloatArray
    qfrc_bias: FloatArray
    qpos_ids: IntArray
    dof_ids: IntArray
    lo: FloatArray
    hi: FloatArray
    kind: IntArray
    act_ids: IntArray
    ff: FloatArray

    @classmethod
    def of(cls, data: mujoco.MjData, qpos_ids: IntArray, dof_ids: IntArray, joint_range: FloatArray,
           kind: IntArray, act_ids: IntArray, ff: FloatArray) -> ServoBuffers:
        """The buffers of ``data`` for the arm joints ``qpos_ids``/``dof_ids`` (``joint_range``
        ``(n, 2)`` rad)."""
        def i64(a: NDArray[np.integer]) -> IntArray:
            return np.ascontiguousarray(a, dtype=np.int64)

        return cls(data.qpos, data.qvel, data.ctrl, data.qfrc_applied, data.qfrc_bias, i64(qpos_ids), i64(dof_ids),
                   np.ascontiguousarray(joint_range[:, 0], dtype=float), np.ascontiguousarray(joint_range[:, 1], dtype=float),
                   i64(kind), i64(act_ids), np.ascontiguousarray(ff, dtype=float))


@njit(cache=True, nogil=True)
def _substep(s, h, prev, accel, q_ref, lead, kp, kd, tau_arm, powered,  # type: ignore[no-untyped-def]  # pragma: no cover - compiled
             qpos, qvel, ctrl, qfrc_applied, qfrc_bias, qpos_ids, dof_ids, lo, hi, kind, act_ids, ff):
    fs = s * h
    fe = (s + 1) * h
    for i in range(q_ref.shape[0]):
        v_start = prev[i] + accel[i] * fs
        v_end = prev[i] + accel[i] * fe
        qm = qpos[qpos_ids[i]]
        x = min(q_ref[i], qm + lead)
        x = max(x, qm - lead)
        x = min(x, hi[i])
        x = max(x, lo[i])
        k = kind[i]
        if k == 0:
            ctrl[act_ids[i]] = x + ff[i] * v_end
        elif k == 1:
            ctrl[act_ids[i]] = v_end
        else:
            ctrl[act_ids[i]] = kp * (x - qm) + kd * (v_start - qvel[dof_ids[i]])
        q_ref[i] = x + v_end * h
        dof = dof_ids[i]
        qfrc_applied[dof] = (qfrc_bias[dof] + tau_arm[i]) * powered[i]


def servo_substep(b: ServoBuffers, s: int, h: float, prev: FloatArray, accel: FloatArray, q_ref: FloatArray,
                  lead: float, kp: float, kd: float, tau_arm: FloatArray, powered: FloatArray) -> None:
    """Substep ``s`` of the servo (module docstring), compiled: updates ``q_ref`` ``(n,)`` in
    place and writes ``ctrl`` and ``qfrc_applied`` of ``b``'s data."""
    _substep(s, h, prev, accel, q_ref, lead, kp, kd, tau_arm, powered, b.qpos, b.qvel, b.ctrl, b.qfrc_applied,
             b.qfrc_bias, b.qpos_ids, b.dof_ids, b.lo, b.hi, b.kind, b.act_ids, b.ff)


def servo_substep_reference(b: ServoBuffers, s: int, h: float, prev: FloatArray, accel: FloatArray, q_ref: FloatArray,
                            lead: float, kp: float, kd: float, tau_arm: FloatArray, powered: FloatArray) -> None:
    """:func:`servo_substep` in numpy (the reference the kernel is tested against)."""
    qpos_ids, dofs = b.qpos_ids, b.dof_ids
    v_start = prev + accel * (s * h)
    v_end = prev + accel * ((s + 1) * h)
    qm = b.qpos[qpos_ids]
    np.minimum(q_ref, qm + lead, out=q_ref)
    np.maximum(q_ref, qm - lead, out=q_ref)
    np.minimum(q_ref, b.hi, out=q_ref)
    np.maximum(q_ref, b.lo, out=q_ref)
    pos, vel, mot = (np.flatnonzero(b.kind == k) for k in (0, 1, 2))
    b.ctrl[b.act_ids[pos]] = q_ref[pos] + b.ff[pos] * v_end[pos]
    b.ctrl[b.act_ids[vel]] = v_end[vel]
    b.ctrl[b.act_ids[mot]] = kp * (q_ref[mot] - qm[mot]) + kd * (v_start[mot] - b.qvel[dofs[mot]])
    q_ref += v_end * h
    b.qfrc_applied[dofs] = (b.qfrc_bias[dofs] + tau_arm) * powered


def implicit_servo_damping(model: mujoco.MjModel) -> dict[int, tuple[int, float]]:
    """Move the velocity gain of every position or velocity servo (fixed gain, affine bias
    with ``biasprm[2] < 0``) on a hinge or slide joint into that joint's damping, in
    ``model`` (the simulation's own copy), when the model integrates with Euler and its
    implicit joint damping is on (module docstring): ``dof_damping += -biasprm[2] gear^2``,
    ``biasprm[2] = 0``. The servo's force ``kp (ctrl - q) - kv qdot`` is the same in
    continuous time; MuJoCo's Euler step integrates the damping part implicitly. (The
    actuator's force limit then bounds ``kp (ctrl - q)`` alone.) The implicit integrators
    already treat actuator damping implicitly: nothing is moved.

    Returns:
        ``{actuator id: (dof, damping moved in N m s/rad or N s/m)}``, for
        :func:`ftcontrol.sim.physics.release_actuator`.
    """
    if int(model.opt.integrator) != int(mujoco.mjtIntegrator.mjINT_EULER):
        return {}
    if int(model.opt.disableflags) & int(mujoco.mjtDisableBit.mjDSBL_EULERDAMP):
        return {}
    moved: dict[int, tuple[int, float]] = {}
    joint_kinds = (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
    for a in range(model.nu):
        if int(model.actuator_trntype[a]) != int(mujoco.mjtTrn.mjTRN_JOINT):
            continue
        j = int(model.actuator_trnid[a, 0])
        if int(model.jnt_type[j]) not in joint_kinds:
            continue
        if int(model.actuator_gaintype[a]) != int(mujoco.mjtGain.mjGAIN_FIXED) or \
                int(model.actuator_biastype[a]) != int(mujoco.mjtBias.mjBIAS_AFFINE):
            continue
        kv = -float(model.actuator_biasprm[a, 2])
        if not kv > 0.0:
            continue
        dof = int(model.jnt_dofadr[j])
        damping = kv * float(model.actuator_gear[a, 0]) ** 2
        model.dof_damping[dof] += damping
        model.actuator_biasprm[a, 2] = 0.0
        moved[a] = (dof, damping)
    return moved
