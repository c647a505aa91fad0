"""Task Jacobians and kinematic Hessians of a MuJoCo arm at an end-effector site.

Conventions:

* The arm's joints are the hinge and slide joints on the path from the world to the
  site's body (the site's ancestors), in tree order, except gripper joints (names with
  finger, gripper, knuckle or thumb: a site on a fingertip) unless named in ``joints``;
  other joints of the model (fingers on another branch, free objects) are ignored. ``n``
  is their number.
* The 6-row spatial Jacobian is ``J6 = [Jv; Jw]``: linear velocity of the site point and
  angular velocity of its body, both in world coordinates (MuJoCo's ``mj_jacSite``).
  Columns: hinge ``c`` gives ``[z_c x (p_e - p_c); z_c]``, slide ``c`` gives ``[z_c; 0]``.
* A :class:`Task` picks rows of ``J6``; linear rows are divided by the characteristic
  length ``L`` (metres; default: the arm's reach :attr:`ArmKinematics.reach`), so the task
  Jacobian ``J = S J6`` is dimensionless per radian (per metre for slide joints times L).
* Prismatic (slide) joints, the scaling rule: a slide joint's column is per metre of travel,
  a hinge's per radian; with the linear rows divided by ``L``, a slide moving ``L`` metres
  counts as much as a hinge turning 1 rad at distance ``L`` from the site, so ``r_i`` of a
  slide compares ``L`` metres of travel with a radian. The default ``L`` is the reach: the
  lengths from each joint's anchor to the next and from the last to the site at ``qpos0``,
  plus each *limited* slide joint's largest travel ``max(|lo|, |hi|)``; an unlimited slide
  adds nothing (it has no travel to measure: limit it, or give ``scale``).
* The kinematic Hessian is ``H[k] = dJ/dq_k``, shape ``(n, m, n)``. For a tree of hinge and
  slide joints (``docs/measures.md``, "The kinematic Hessian and the gradients"): if joint
  ``k`` is a strict ancestor of joint ``c`` and ``k`` is a hinge,
  ``d j_c/d q_k = [z_k x Jv_c; z_k x Jw_c]`` (a slide ancestor moves nothing that ``j_c``
  depends on: 0); otherwise (``k = c`` or ``k`` after ``c``)
  ``d j_c/d q_k = [Jw_c x Jv_k; 0]`` where ``Jw_c = z_c`` for a hinge and 0 for a slide.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Literal, NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ftcontrol.core.model_loading import load_model
from ftcontrol.core.task import TASK_ROW_NAMES, Task
from ftcontrol.errors import DimensionError, InputError, JointError, ModelError

__all__ = ["ArmKinematics", "KinematicState", "Task", "load_model", "TASK_ROW_NAMES"]

FloatArray = NDArray[np.float64]

# skew-symmetric fill of [a]x for a = (J6 rows 3..5) and (rows 0..2), see spatial_hessian
_SKEW_POS = np.array([1, 2, 3, 5, 6, 7])
_SKEW_ROWS = np.array([5, 4, 5, 3, 4, 3, 2, 1, 2, 0, 1, 0])
_SKEW_SIGN = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, 1.0] * 2)[:, None]

class KinematicState(NamedTuple):
    """Task kinematics at one configuration.

    Attributes:
        J: ``(m, n)`` scaled task Jacobian.
        H: ``(n, m, n)`` kinematic Hessian, ``H[k] = dJ/dq_k`` (or None if not requested).
    """

    J: FloatArray
    H: FloatArray | None


_GRIPPER = re.compile(r"finger|gripper|knuckle|thumb", re.IGNORECASE)
"""Joint names left out of an arm's default chain (a gripper's joints)."""


def _joint_names(model: mujoco.MjModel, ids: Sequence[int]) -> list[str]:
    return [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(j)) or f"joint{int(j)}" for j in ids]


def _site_id(model: mujoco.MjModel, site: str) -> int:
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site)
    if sid < 0:
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, i) for i in range(model.nsite)]
        bodies = [model.body(b).name for b in range(1, model.nbody) if model.body(b).name]
        raise ModelError(f"unknown site {site!r}; the model's sites are: {', '.join(n or '?' for n in names) or '(none)'}"
                         f"; a body (URDF link) may be named instead: {', '.join(bodies) or '(none)'}", field="site")
    return int(sid)


def _arm_chain(model: mujoco.MjModel, sid: int, site: str, joints: Sequence[str] | None) -> list[int]:
    """The 1-dof (hinge or slide) joints from the world to the site's body, in tree order,
    restricted to ``joints`` when given."""
    chain: list[int] = []
    body = int(model.site_bodyid[sid])
    while body > 0:
        start, num = int(model.body_jntadr[body]), int(model.body_jntnum[body])
        for j in range(start + num - 1, start - 1, -1):
            if int(model.jnt_type[j]) in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
                chain.append(j)
        body = int(model.body_parentid[body])
    chain.reverse()
    chain_names = _joint_names(model, chain)
    if joints is None:  # the default: the chain without gripper joints (a site on a fingertip)
        kept = [j for j, nm in zip(chain, chain_names) if not _GRIPPER.search(nm)]
        chain = kept or chain
    if joints is not None:
        sel = []
        for name in joints:
            if name not in chain_names:
                raise JointError(
                    f"joint {name!r} is not a hinge or slide joint moving site {site!r}; "
                    f"valid joints: {', '.join(chain_names)}",
                    field="joints",
                )
            sel.append(chain[chain_names.index(name)])
        chain = sorted(set(sel), key=chain.index)
    if not chain:
        raise JointError(f"no hinge or slide joint moves site {site!r}", field="site")
    return chain


def _ancestors(model: mujoco.MjModel, dof_ids: NDArray[np.int64]) -> NDArray[np.bool_]:
    """``anc[k, c]``: arm joint ``k`` is a strict ancestor of arm joint ``c`` in the dof tree."""
    n = len(dof_ids)
    anc = np.zeros((n, n), dtype=bool)
    pos = {int(d): i for i, d in enumerate(dof_ids)}
    for c, dof in enumerate(dof_ids):
        parent = int(model.dof_parentid[dof])
        while parent >= 0:
            if parent in pos:
                anc[pos[parent], c] = True
            parent = int(model.dof_parentid[parent])
    return anc


class ArmKinematics:
    """Jacobian, kinematic Hessian and reach of an arm at a site of a MuJoCo model.

    Args:
        model: compiled model.
        site: end-effector site name.
        task: rows of the spatial Jacobian (see :class:`Task`).
        scale: characteristic length ``L`` in metres dividing the linear rows; ``None``
            means :attr:`reach`.
        joints: names of the joints to treat as the arm's joints (must be hinge or slide
            ancestors of the site); ``None`` means all of them.

    Raises:
        ModelError: unknown site (the message lists the model's sites).
        JointError: unknown joint, or one that does not move the site.
        InputError: a non-positive or non-finite scale.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        site: str = "ee",
        task: str | Sequence[int | str] | Task = "pose",
        scale: float | None = None,
        joints: Sequence[str] | None = None,
    ) -> None:
        self.model = model
        self.site_name = site
        self.site_id = _site_id(model, site)
        self.task = Task.parse(task)
        chain = _arm_chain(model, self.site_id, site, joints)

        self.joint_ids: NDArray[np.int64] = np.asarray(chain, dtype=np.int64)
        self.joint_names: tuple[str, ...] = tuple(_joint_names(model, chain))
        self.dof_ids: NDArray[np.int64] = np.asarray([model.jnt_dofadr[j] for j in chain], dtype=np.int64)
        self.qpos_ids: NDArray[np.int64] = np.asarray([model.jnt_qposadr[j] for j in chain], dtype=np.int64)
        self.is_hinge: NDArray[np.bool_] = np.asarray(
            [int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE) for j in chain], dtype=bool
        )
        n = len(chain)
        self.n = n
        anc = _ancestors(model, self.dof_ids)  # anc[k, c]: joint k is a strict ancestor of joint c
        self._ancestor = anc
        self._anc_b = anc[:, None, :]
        self._anc_f = self._anc_b.astype(np.float64)

        self.range: FloatArray = np.where(
            model.jnt_limited[self.joint_ids][:, None].astype(bool),
            model.jnt_range[self.joint_ids],
            np.array([-np.inf, np.inf]),
        )
        self._data = mujoco.MjData(model)
        self.reach = self._compute_reach()
        if scale is None:
            scale = self.reach
        if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale > 0):
            raise InputError(f"scale must be a positive length in metres, got {scale!r}", field="scale")
        self.scale = float(scale)
        self._cache_row_selection()
        # scratch buffers
        self._jac = np.zeros((6, model.nv))
        self._skew = np.zeros((2, n, 3, 3))
        self._jvw = np.zeros((3, 2 * n))
        self._H6 = np.zeros((n, 6, n))

    def _cache_row_selection(self) -> None:
        """Row selection and ``1/L`` scaling of the task rows (constant per arm)."""
        rows = np.asarray(self.task.rows)
        self._rows = rows
        self._row_scale: FloatArray = np.where(rows < 3, 1.0 / self.scale, 1.0)
        self._row_scale_j: FloatArray = self._row_scale[:, None]
        self._row_scale_h: FloatArray = self._row_scale[None, :, None]
        contiguous = bool(np.all(np.diff(rows) == 1))
        # a slice (a view, no copy) when the rows are contiguous (pose, position, planar-xy)
        self._row_sel: slice | NDArray[np.int64] = slice(int(rows[0]), int(rows[-1]) + 1) if contiguous else rows

    # ------------------------------------------------------------------ geometry
    @property
    def task_rows(self) -> NDArray[np.int64]:
        """``(m,)`` the rows of ``J6 = [Jv; Jw]`` the task keeps, in order."""
        return self._rows  # type: ignore[no-any-return]

    @property
    def row_scale(self) -> FloatArray:
        """``(m,)`` the factor of each task row: ``1/L`` on linear rows, 1 on angular ones."""
        return self._row_scale

    @property
    def ancestors(self) -> NDArray[np.bool_]:
        """``(n, n)`` bool, ``[k, c]``: arm joint ``k`` is a strict ancestor of arm joint ``c``."""
        return self._ancestor

    def task_jacobian(self, J6: FloatArray) -> FloatArray:
        """The scaled task Jacobian ``S J6`` ``(m, n)`` of an unscaled spatial Jacobian ``(6, n)``."""
        return J6[self._row_sel] * self._row_scale_j  # type: ignore[no-any-return]

    def task_vector(self, v6: FloatArray) -> FloatArray:
        """The task rows of a 6-vector ``[v; omega]``, scaled like the Jacobian's rows: ``(m,)``."""
        return v6[self._row_sel] * self._row_scale  # type: ignore[no-any-return]

    @property
    def m(self) -> int:
        """Task dimension."""
        return self.task.m

    @property
    def redundancy(self) -> int:
        """Degree of redundancy ``n - m`` of the intact arm."""
        return self.n - self.m

    def _compute_reach(self) -> float:
        d = self._data
        d.qpos[:] = self.model.qpos0
        mujoco.mj_kinematics(self.model, d)
        anchors = [d.xanchor[j].copy() for j in self.joint_ids]
        pts = [*anchors, d.site_xpos[self.site_id].copy()]
        reach = sum(float(np.linalg.norm(b - a)) for a, b in zip(pts[:-1], pts[1:]))
        for i, j in enumerate(self.joint_ids):
            if not self.is_hinge[i]:
                lo, hi = self.range[i]
                if np.isfinite(lo) and np.isfinite(hi):  # an unlimited slide has no travel to add
                    reach += float(max(abs(lo), abs(hi)))
        return reach if reach > 1e-9 else 1.0

    def check_q(self, q: ArrayLike, *, source: str = "q") -> FloatArray:
        """Validate a configuration vector of length ``n`` (finite).

        Raises:
            DimensionError: wrong length or a non-finite entry.
        """
        qq = np.asarray(q, dtype=np.float64).reshape(-1)
        if qq.shape != (self.n,):
            raise DimensionError(
                f"expected {self.n} joint values ({', '.join(self.joint_names)}), got {qq.size}", field=source
            )
        if not np.all(np.isfinite(qq)):
            raise DimensionError("holds a NaN or infinite value", field=source)
        return qq

    def set_q(self, data: mujoco.MjData, q: ArrayLike) -> None:
        """Write the arm joint angles into ``data.qpos`` and update positions
        (``mj_kinematics`` and ``mj_comPos``); other coordinates keep their values."""
        data.qpos[self.qpos_ids] = q
        mujoco.mj_kinematics(self.model, data)
        mujoco.mj_comPos(self.model, data)

    def q_of(self, data: mujoco.MjData) -> FloatArray:
        """The arm joint angles held in ``data.qpos``."""
        return data.qpos[self.qpos_ids].copy()

    # ------------------------------------------------------------------ Jacobians
    def spatial_jacobian(self, data: mujoco.MjData) -> FloatArray:
        """Unscaled ``(6, n)`` Jacobian ``[Jv; Jw]`` at the state held in ``data``
        (positions must be up to date: after ``mj_kinematics`` and ``mj_comPos`` or a step)."""
        jac = self._jac
        mujoco.mj_jacSite(self.model, data, jac[:3], jac[3:], self.site_id)
        return jac[:, self.dof_ids]

    def jacobian(self, data: mujoco.MjData) -> FloatArray:
        """Scaled ``(m, n)`` task Jacobian at the state held in ``data``."""
        J6 = self.spatial_jacobian(data)
        return J6[self._row_sel] * self._row_scale_j

    def spatial_hessian(self, J6: FloatArray) -> FloatArray:
        """Analytic kinematic Hessian ``(n, 6, n)`` of the unscaled spatial Jacobian ``J6``
        (``H6[k] = dJ6/dq_k``) from the tree formulas in the module docstring."""
        n = self.n
        # S[0, k] = [z_k]x (zero for slides since Jw_k = 0), S[1, k] = [Jv_k]x, filled in one
        # fancy assignment: entries (0,1),(0,2),(1,0),(1,2),(2,0),(2,1) = -c, b, c, -a, -b, a.
        S = self._skew
        S.reshape(2, n, 9)[:, :, _SKEW_POS] = (J6[_SKEW_ROWS] * _SKEW_SIGN).reshape(2, 6, n).transpose(0, 2, 1)
        Jvw = self._jvw
        Jvw[:, :n] = J6[:3]
        Jvw[:, n:] = J6[3:]
        anc = S[0] @ Jvw  # (n, 3, 2n): [z_k x Jv_c | z_k x Jw_c]
        other_v = S[1] @ J6[3:]  # Jv_k x Jw_c = -(Jw_c x Jv_k)
        H = self._H6
        np.subtract(0.0, other_v, out=H[:, :3, :])
        np.copyto(H[:, :3, :], anc[:, :, :n], where=self._anc_b)
        np.multiply(anc[:, :, n:], self._anc_f, out=H[:, 3:, :])
        return H.copy()

    def task_hessian(self, J6: FloatArray) -> FloatArray:
        """Analytic Hessian ``(n, m, n)`` of the scaled task Jacobian (a new array)."""
        self.spatial_hessian(J6)
        return self._H6[:, self._row_sel, :] * self._row_scale_h

    def evaluate(self, q: ArrayLike, *, hessian: bool = True, method: Literal["analytic", "fd"] = "analytic") -> KinematicState:
        """Task Jacobian (and Hessian) at configuration ``q`` (length ``n``), computed on
        a private ``MjData`` (other coordinates at ``qpos0``).

        Args:
            method: ``"analytic"`` (tree formulas) or ``"fd"`` (central differences of the
                Jacobian, step ``1e-6``; the fallback for anything the formulas do not cover).
        """
        qq = self.check_q(q)
        d = self._data
        d.qpos[:] = self.model.qpos0
        self.set_q(d, qq)
        J6 = self.spatial_jacobian(d).copy()
        J = J6[self._row_sel] * self._row_scale_j
        if not hessian:
            return KinematicState(J, None)
        if method == "analytic":
            return KinematicState(J, self.task_hessian(J6))
        if method == "fd":
            return KinematicState(J, self.hessian_fd(qq))
        raise InputError(f"unknown Hessian method {method!r}: use analytic or fd", field="method")

    def hessian_fd(self, q: ArrayLike, eps: float = 1e-6) -> FloatArray:
        """Task Hessian ``(n, m, n)`` by central finite differences of the Jacobian."""
        qq = self.check_q(q)
        d = self._data
        H = np.zeros((self.n, self.m, self.n))
        for k in range(self.n):
            Js = []
            for sgn in (1.0, -1.0):
                d.qpos[:] = self.model.qpos0
                qk = qq.copy()
                qk[k] += sgn * eps
                self.set_q(d, qk)
                Js.append(self.jacobian(d).copy())
            H[k] = (Js[0] - Js[1]) / (2 * eps)
        return H

    def structurally_intolerant(
        self, working: ArrayLike | None = None, *, samples: int = 24, seed: int = 0, tol: float = 1e-6
    ) -> tuple[int, ...]:
        """Joints whose relative manipulability is zero at every sampled configuration.

        Such a joint (e.g. the elbow of a 7-DOF arm with a spherical wrist under a 6-D pose
        task: it alone changes the shoulder-wrist distance) is fault intolerant everywhere;
        no redundancy resolution can change that, so the strategies leave it out of their
        worst cases. ``samples`` configurations are drawn uniformly within the joint limits
        (``[-pi, pi]`` where unlimited) with a fixed ``seed``; ``working`` (bool mask) restricts
        the Jacobian to those columns. Returns indices into the arm's joints.
        """
        from ftcontrol.core.measures import fault_tolerance

        mask = np.ones(self.n, dtype=bool) if working is None else np.asarray(working, dtype=bool)
        idx = np.flatnonzero(mask)
        if idx.size <= self.m:
            return ()
        lo = np.where(np.isfinite(self.range[:, 0]), self.range[:, 0], -np.pi)
        hi = np.where(np.isfinite(self.range[:, 1]), self.range[:, 1], np.pi)
        rng = np.random.default_rng(seed)
        always = np.ones(idx.size, dtype=bool)
        for _ in range(samples):
            J = self.evaluate(rng.uniform(lo, hi), hessian=False).J[:, idx]
            ft = fault_tolerance(J)
            if ft.rank < self.m:
                continue
            always &= ft.r <= tol
            if not always.any():
                break
        return tuple(int(i) for i in idx[always])

    def site_pose(self, data: mujoco.MjData) -> tuple[FloatArray, FloatArray]:
        """World position ``(3,)`` and rotation matrix ``(3, 3)`` of the site in ``data``."""
        return data.site_xpos[self.site_id].copy(), data.site_xmat[self.site_id].reshape(3, 3).copy()

    def forward(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Site position and rotation at configuration ``q`` (private data)."""
        qq = self.check_q(q)
        d = self._data
        d.qpos[:] = self.model.qpos0
        self.set_q(d, qq)
        return self.site_pose(d)
