"""Model mismatch: the controller plans with an arm whose link lengths and masses are off.

A scenario's ``[model_error]`` table makes the controller's model differ from the one MuJoCo
simulates::

    [model_error]
    length = 0.03            # relative: std of the link-length factors, or the fixed offset
    mass = 0.05              # relative: std of the mass factors, or the fixed offset
    distribution = "normal"  # "normal": factors 1 + std * N(0, 1), seeded; "fixed": 1 + value
    seed = 0                 # seeds the "normal" draws (independent of the scenario's seed)
    feedback = "measured"    # the task error from the true end-effector pose, or "model"

The equations. Let ``b_1`` be the body of the arm's first joint and ``b_1, ..., b_K`` the
bodies from it to the end-effector site's body (the kinematic chain), ``p_k`` body ``b_k``'s
offset from its parent (``body_pos``, m, in the parent's frame), ``a_k`` the anchors of the
arm joints on ``b_k`` (``jnt_pos``, m, in ``b_k``'s frame) and ``s`` the site's offset in
``b_K`` (``site_pos``). The controller's model has, with factors ``f_1, ..., f_K, f_s``,

    ``p_k' = f_k p_k``,  ``a_k' = f_k a_k``,  ``s' = f_s s``

(each link keeps its direction and its length is scaled by ``f``; the joints' axes and
ranges are unchanged), and for every body ``c`` moved by the arm (the subtree of ``b_1``)
with factors ``g_c``,

    ``m_c' = g_c m_c``,  ``I_c' = g_c I_c``  (mass in kg, principal inertia in kg m^2).

``distribution = "fixed"``: ``f = 1 + length`` and ``g = 1 + mass`` for every link and body
(with ``f`` fixed the controller's forward kinematics is the true one scaled by ``f`` about
the origin of ``b_1``'s parent: ``x'(q) - o = f (x(q) - o)`` for every ``q``, rotations
equal). ``"normal"``: ``f = 1 + length xi``, ``g = 1 + mass eta`` with ``xi`` (``K + 1`` draws,
links in chain order then the site) and ``eta`` (one per body of the subtree, in body-id
order) independent standard normals from ``numpy.random.default_rng(seed)``.

What uses which model. MuJoCo simulates the true model. The controller (its Jacobian, its
measures ``r_i``, its limits) evaluates the wrong one at the measured joint angles; with
``feedback = "measured"`` (default) its task error is that of the true end-effector pose, as
with an external tracker (the controller is given the target shifted by its model's
forward-kinematics error, so ``e = x_target - x_true``); with ``"model"`` it closes the loop
on its own forward kinematics (a length error then offsets the end effector by the model's
error, centimetres for a few percent on a metre-long arm). The low-level servo's gravity and
Coriolis compensation and its ramp feed-forward ``M a`` use the wrong masses and lengths,
evaluated at the state of each physics substep. The recorded ``pos_err`` and ``ori_err`` (and
so ``task_completed`` and recovery) are the true errors. The start search and the
``ft-limits`` certificate use the true model.

A table with both values 0 (or no table) changes nothing: the run is the plain one, bit for
bit.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from typing import Literal

import mujoco
import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from ftcontrol.core.kinematics import ArmKinematics

__all__ = ["ModelErrorSection", "ModelScales", "ControllerModel", "model_scales", "perturbed_model", "controller_model"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]

MAX_RELATIVE_ERROR = 0.3
"""The largest ``length`` and ``mass`` (a std of 0.3 already draws factors near 0 at 3 sigma)."""


class ModelErrorSection(BaseModel):
    """``[model_error]``: the controller's model off by relative errors in link lengths and
    masses (the equations: :mod:`ftcontrol.sim.model_error`)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    length: float = Field(default=0.0, ge=-MAX_RELATIVE_ERROR, le=MAX_RELATIVE_ERROR,
                          description="relative link-length error: the std of the factors (normal) or the offset (fixed)")
    mass: float = Field(default=0.0, ge=-MAX_RELATIVE_ERROR, le=MAX_RELATIVE_ERROR,
                        description="relative mass and inertia error: the std of the factors (normal) or the offset (fixed)")
    distribution: Literal["normal", "fixed"] = Field(
        default="normal", description='"normal": factors 1 + value * N(0, 1) per link and body, seeded; "fixed": 1 + value')
    seed: int = Field(default=0, ge=0, le=2**32 - 1, description='seeds the "normal" draws')
    feedback: Literal["measured", "model"] = Field(
        default="measured", description='task error from the true end-effector pose ("measured") or from the '
        "controller's own forward kinematics (\"model\")")

    @field_validator("length", "mass")
    @classmethod
    def _fin(cls, v: float) -> float:
        if not math.isfinite(v):
            raise ValueError("must be a finite number (got NaN or infinity)")
        return v

    @model_validator(mode="after")
    def _std(self) -> ModelErrorSection:
        if self.distribution == "normal" and (self.length < 0 or self.mass < 0):
            raise ValueError('with distribution = "normal", length and mass are standard deviations (>= 0)')
        return self

    @property
    def is_zero(self) -> bool:
        """No error at all: the controller's model is the true one."""
        return self.length == 0.0 and self.mass == 0.0


@dataclass(frozen=True)
class ModelScales:
    """The factors of :func:`model_scales`: ``links`` ``(K,)`` body ids of the chain
    ``b_1..b_K`` and their length factors ``f`` ``(K,)``, the site's factor ``f_site``, and
    ``bodies`` (the subtree of ``b_1``) with their mass factors ``g``."""

    links: IntArray
    f: FloatArray
    f_site: float
    bodies: IntArray
    g: FloatArray


def _chain_bodies(model: mujoco.MjModel, kin: ArmKinematics) -> IntArray:
    first = int(model.jnt_bodyid[kin.joint_ids[0]])
    body = int(model.site_bodyid[kin.site_id])
    out = []
    while body != first:
        out.append(body)
        body = int(model.body_parentid[body])
        if body <= 0:  # pragma: no cover - the site is below the first arm joint by construction
            raise ValueError("the site is not below the arm's first joint")
    out.append(first)
    return np.asarray(out[::-1], dtype=np.int64)


def _subtree(model: mujoco.MjModel, root: int) -> IntArray:
    ids = [b for b in range(model.nbody) if b == root or _descends(model, b, root)]
    return np.asarray(ids, dtype=np.int64)


def _descends(model: mujoco.MjModel, b: int, root: int) -> bool:
    while b > 0:
        b = int(model.body_parentid[b])
        if b == root:
            return True
    return False


def model_scales(model: mujoco.MjModel, kin: ArmKinematics, err: ModelErrorSection) -> ModelScales:
    """The length factors ``f`` of the chain's links and the site and the mass factors ``g``
    of the arm's bodies (module docstring)."""
    links = _chain_bodies(model, kin)
    bodies = _subtree(model, int(links[0]))
    if err.distribution == "fixed":
        f = np.full(links.size + 1, 1.0 + err.length)
        g = np.full(bodies.size, 1.0 + err.mass)
    else:
        rng = np.random.default_rng(err.seed)
        f = 1.0 + err.length * rng.standard_normal(links.size + 1)
        g = 1.0 + err.mass * rng.standard_normal(bodies.size)
    if np.any(f <= 0.0) or np.any(g <= 0.0):  # pragma: no cover - 1/300 chance per draw at the largest std
        raise ValueError(f"model_error seed {err.seed} draws a non-positive factor; choose another seed")
    return ModelScales(links, f[:-1].copy(), float(f[-1]), bodies, g)


def perturbed_model(model: mujoco.MjModel, kin: ArmKinematics, scales: ModelScales) -> mujoco.MjModel:
    """A copy of ``model`` with the links, joint anchors, site, masses and inertias scaled."""
    pm = copy.copy(model)
    for b, f in zip(scales.links, scales.f):
        pm.body_pos[b] = model.body_pos[b] * f
        for j in range(int(model.body_jntadr[b]), int(model.body_jntadr[b] + model.body_jntnum[b])):
            pm.jnt_pos[j] = model.jnt_pos[j] * f
    pm.site_pos[kin.site_id] = model.site_pos[kin.site_id] * scales.f_site
    pm.body_mass[scales.bodies] = model.body_mass[scales.bodies] * scales.g
    pm.body_inertia[scales.bodies] = model.body_inertia[scales.bodies] * scales.g[:, None]
    return pm


class ControllerModel:
    """The controller's (wrong) model and its two data: one for the controller's kinematics
    at the measured joint angles, one for the servo's dynamics feed-forward.

    Attributes:
        model: the perturbed MuJoCo model; kinematics: the arm on it (same joints, site,
            task and length scale ``L`` as the true arm); scales: the factors.
    """

    def __init__(self, model: mujoco.MjModel, kinematics: ArmKinematics, scales: ModelScales, feedback: str) -> None:
        self.model = model
        self.kinematics = kinematics
        self.scales = scales
        self.feedback = feedback
        self.kin_data = mujoco.MjData(model)
        self.dyn_data = mujoco.MjData(model)
        self._qinv = np.empty(4)
        self._q = np.empty(4)
        self._dq = np.empty(4)
        self._target = np.empty(3)
        self._quat = np.empty(4)

    def kinematic_data(self, data: mujoco.MjData) -> mujoco.MjData:
        """The controller's view of ``data``: its model's positions at ``data``'s ``qpos``."""
        cd = self.kin_data
        cd.qpos[:] = data.qpos
        cd.qvel[:] = data.qvel
        cd.time = data.time
        mujoco.mj_kinematics(self.model, cd)
        mujoco.mj_comPos(self.model, cd)
        return cd

    def controller_target(self, data: mujoco.MjData, target_pos: FloatArray, target_quat: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The target given to the controller: with ``feedback = "measured"`` shifted by its
        model's error at the site, ``x_t' = x_t + (x' - x)``, ``R_t' = R_t R^T R'`` (true pose
        ``x, R`` in ``data``, the model's ``x', R'`` in :attr:`kin_data`), so that the
        controller's error ``x_t' - x'`` is the true ``x_t - x`` (and likewise in orientation);
        with ``"model"`` the target itself."""
        if self.feedback != "measured":
            return target_pos, target_quat
        sid = self.kinematics.site_id
        cd = self.kin_data
        np.subtract(cd.site_xpos[sid], data.site_xpos[sid], out=self._target)
        self._target += target_pos
        mujoco.mju_mat2Quat(self._q, data.site_xmat[sid])
        mujoco.mju_negQuat(self._qinv, self._q)
        mujoco.mju_mat2Quat(self._q, cd.site_xmat[sid])
        mujoco.mju_mulQuat(self._dq, self._qinv, self._q)
        mujoco.mju_mulQuat(self._quat, target_quat, self._dq)
        return self._target, self._quat

    def refresh_dynamics(self, data: mujoco.MjData) -> None:
        """The model's inertia ``M'(q)`` and bias forces ``c'(q, qdot)`` (gravity, Coriolis)
        at ``data``'s state, in :attr:`dyn_data` (``qM``, ``qfrc_bias``)."""
        dd = self.dyn_data
        dd.qpos[:] = data.qpos
        dd.qvel[:] = data.qvel
        dd.time = data.time
        mujoco.mj_fwdPosition(self.model, dd)
        mujoco.mj_fwdVelocity(self.model, dd)


def controller_model(model: mujoco.MjModel, kin: ArmKinematics, err: ModelErrorSection | None) -> ControllerModel | None:
    """The controller's model for ``[model_error]``, or None when there is no error."""
    if err is None or err.is_zero:
        return None
    scales = model_scales(model, kin, err)
    pm = perturbed_model(model, kin, scales)
    pkin = ArmKinematics(pm, kin.site_name, kin.task, kin.scale, list(kin.joint_names))
    return ControllerModel(pm, pkin, scales, err.feedback)

