"""The reachability oracle: after joint ``i`` locks at angle ``a`` at path instant ``t_k``,
can the reduced arm follow the rest of the path within its joint limits, continuously?

The path is given at ``N + 1`` samples ``x_0 .. x_N`` at times ``t_0 = 0 < ... < t_N = T``
(a :class:`ReachProblem`, built with :func:`build_reach_problem`). A lock of joint ``i`` at
sample ``k`` in configuration ``q`` (on the path: ``f(q) = x_k``) freezes ``q_i = a = q[i]``;
the oracle then *continues* the reduced arm (the other ``n - 1`` joints) from ``q`` through
``x_{k+1} .. x_N``: at each sample the damped-least-squares Newton iteration

    dq_F = J_F^T (J_F J_F^T + lambda I)^{-1} e + (I - J_F^+ J_F) z,    e = S [(p* - p)/L; e_o]

(``F`` the free joints, ``J_F`` their columns of the scaled task Jacobian, ``S`` the task's
rows, ``L`` the characteristic length, ``e_o`` the orientation error as a rotation vector; ``z``,
at the first iteration only, a self-motion step of at most a share ``d`` of the sample's
smallest step bound,
up the gradient of ``log det(J_F J_F^T)`` (the reduced arm's manipulability: away from the
boundary of what it can reach) and away from the joint limits, :meth:`ReducedArmIK.drift`;
zero where the reduced arm has no null space) is run from the previous sample's solution
until ``||e|| <= tol`` (task units). The lock *survives* when every later sample
converges within the real joint limits and, between consecutive samples, every joint moves
at most ``min(max_jump, speed_i (t_{j+1} - t_j) * speed_slack)`` rad (a larger move is a branch
change or a motion faster than the joint's speed limit: the controller could not follow it).
The continuation is tried with each share ``d`` of :attr:`ReachProblem.drifts` in turn (by
default 0: minimum-norm steps, then 0.3) until one survives.

What a verdict certifies, and what it does not:

* ``survives = True`` is a *witness*: a continuous reduced-arm motion through every later
  sample exists (the continuation found it), within the limits, at the sampled resolution
  (between samples nothing is checked but the size of the step).
* ``survives = False`` is *not a proof of impossibility*. Where the reduced arm is
  non-redundant (the planar 3R under a 2-D task, ``n - 1 = m``) its continuation is unique on
  its branch and the verdict is exact up to resolution (the tests check it against the
  closed-form inverse kinematics). Where it is still redundant (the iiwa under the position
  task: 6 joints, 3 task rows) the continuation follows one motion of a 3-D self-motion
  manifold (minimum-norm steps with the drift ``z``); another motion might have gone on.

:func:`lock_survives` answers one lock; :func:`survival_map` (what the risk map and the
planner call) answers every ``(joint, instant)`` of a whole motion ``q(t)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ftcontrol.control import orientation_error
from ftcontrol.core.kinematics import ArmKinematics
from ftcontrol.errors import DimensionError, InputError
from ftcontrol.sim.trajectories import Path as TargetPath

__all__ = [
    "DEFAULT_SAMPLES",
    "DRIFTS",
    "LockVerdict",
    "ReachProblem",
    "ReducedArmIK",
    "SurvivalMap",
    "build_reach_problem",
    "lock_survives",
    "survival_map",
]

FloatArray = NDArray[np.float64]

DEFAULT_SAMPLES = 48
"""Path intervals of a :class:`ReachProblem` by default (``N``; ``N + 1`` samples)."""

_MARGIN = 1e-3  # rad kept inside the real joint ranges
_ITERS = 40  # Newton iterations per sample at most
DRIFTS = (0.0, 0.3)
"""The continuations :func:`lock_survives` tries, in order, until one survives: the share of the
smallest step bound its self-motion drift may take per sample (0: plain minimum-norm steps)."""


@dataclass(frozen=True)
class ReachProblem:
    """A target path at ``N + 1`` samples, the arm and what bounds its motion.

    Attributes:
        kinematics: the arm and its task (rows, scale ``L``).
        times: ``(N + 1,)`` sample times (s), increasing, ``times[0] = 0``.
        positions: ``(N + 1, 3)`` target positions (m, world frame).
        quats: ``(N + 1, 4)`` target orientations (unit quaternions ``w, x, y, z``; ignored by
            rows the task does not hold).
        lower, upper: ``(n,)`` joint limits the motions must stay in (rad; the real range less
            1 mrad, ``-pi .. pi`` where unlimited).
        speed: ``(n,)`` joint speed limits (rad/s; ``inf`` for none).
        speed_slack: factor on ``speed * dt`` allowed between samples (>= 1 absorbs the
            sampling: the controller moves continuously, the check is between samples).
        max_jump: largest joint move between consecutive samples (rad).
        tol: task error at which a sample has converged (task units: m / L and rad).
        drifts: the continuations tried (:data:`DRIFTS`).
        clearance: the obstacle clearance ``q -> m`` (:class:`ftcontrol.sim.clearance.Clearance`)
            every configuration of a continuation must keep at least ``clearance_margin``
            (reason ``obstacle`` otherwise); None: no obstacles.
        clearance_margin: m.
    """

    kinematics: ArmKinematics
    times: FloatArray
    positions: FloatArray
    quats: FloatArray
    lower: FloatArray
    upper: FloatArray
    speed: FloatArray
    speed_slack: float = 1.5
    max_jump: float = 0.35
    tol: float = 1e-7
    drifts: tuple[float, ...] = DRIFTS
    clearance: Callable[[FloatArray], float] | None = None
    clearance_margin: float = 0.0

    def blocked(self, q: FloatArray) -> bool:
        """Whether ``q`` comes nearer an obstacle than ``clearance_margin`` (False without obstacles)."""
        return self.clearance is not None and self.clearance(q) < self.clearance_margin

    @property
    def samples(self) -> int:
        """``N + 1``: the number of path samples."""
        return int(self.times.size)

    @property
    def n(self) -> int:
        """The arm's joint count."""
        return self.kinematics.n

    def step_bound(self, k: int) -> FloatArray:
        """``(n,)`` the largest move (rad) of each joint from sample ``k`` to ``k + 1``."""
        dt = float(self.times[k + 1] - self.times[k])
        return np.minimum(self.max_jump, self.speed * dt * self.speed_slack)

    def link_bound(self, k: int) -> FloatArray:
        """``(n,)`` the largest move (rad) of each joint from sample ``k`` to ``k + 1`` that a
        planned motion may make: ``min(max_jump, speed_i dt)`` (no slack: the controller must
        track it)."""
        dt = float(self.times[k + 1] - self.times[k])
        return np.minimum(self.max_jump, self.speed * dt)

    def instant(self, t: float) -> int:
        """The sample nearest to time ``t`` (s)."""
        return int(np.argmin(np.abs(self.times - float(t))))


def build_reach_problem(
    kin: ArmKinematics, path: TargetPath, *, samples: int = DEFAULT_SAMPLES, speed: ArrayLike | None = None,
    speed_slack: float = 1.5, max_jump: float = 0.35, tol: float = 1e-7, drifts: Sequence[float] = DRIFTS,
    clearance: Callable[[FloatArray], float] | None = None, clearance_margin: float = 0.0,
) -> ReachProblem:
    """The :class:`ReachProblem` of ``path`` at ``samples + 1`` evenly spaced times.

    Args:
        kin: the arm and its task.
        path: the end-effector target path (e.g. ``Simulation.path``).
        samples: ``N``, the number of intervals (>= 1).
        speed: ``(n,)`` joint speed limits (rad/s), or one value, or None for none.
        speed_slack, max_jump, tol, drifts, clearance, clearance_margin: see :class:`ReachProblem`
            (``clearance=Clearance.for_scenario(sc)``, ``clearance_margin=...margin``: obstacles respected).

    Raises:
        InputError: ``samples < 1``, a non-positive speed limit, slack or tolerance.
    """
    if int(samples) < 1:
        raise InputError(f"must be >= 1, got {samples}", field="samples")
    if not (speed_slack > 0 and max_jump > 0 and tol > 0):
        raise InputError(f"speed_slack, max_jump and tol must be > 0, got {speed_slack}, {max_jump}, {tol}",
                         field="oracle")
    n = kin.n
    sp = np.full(n, math.inf) if speed is None else np.broadcast_to(np.asarray(speed, dtype=np.float64), (n,)).copy()
    if not np.all(sp > 0):
        raise InputError(f"joint speed limits must be > 0, got {sp.tolist()}", field="speed")
    times = np.linspace(0.0, path.duration, int(samples) + 1)
    pos = np.empty((times.size, 3))
    quat = np.empty((times.size, 4))
    for j, t in enumerate(times):
        s = path.sample(float(t))
        pos[j], quat[j] = s.position, s.quat
    rng = kin.range
    lower = np.where(np.isfinite(rng[:, 0]), rng[:, 0] + _MARGIN, -math.pi)
    upper = np.where(np.isfinite(rng[:, 1]), rng[:, 1] - _MARGIN, math.pi)
    if not drifts or any(not 0 <= d <= 1 for d in drifts):
        raise InputError(f"needs one or more shares in [0, 1], got {list(drifts)}", field="drifts")
    return ReachProblem(kin, times, pos, quat, lower, upper, sp, float(speed_slack), float(max_jump), float(tol),
                        tuple(float(d) for d in drifts), clearance, float(clearance_margin))


class LockVerdict(NamedTuple):
    """What :func:`lock_survives` found for one lock.

    Attributes:
        survives: the reduced arm followed every later sample (see the module docstring:
            a witness when True, no proof of impossibility when False).
        first_failing: the first sample it could not reach (index into ``problem.times``),
            or -1 when it survives.
        first_failing_time: that sample's time (s), or NaN.
        max_task_error: the largest converged task error over the samples followed (task
            units: m / L and rad); the failing sample's residual when it fails there.
        reason: "" when it survives; else ``unreachable`` (no convergence within the
            limits), ``jump`` (a joint moves more than ``max_jump``), ``speed`` (more
            than its speed limit allows between the samples) or ``obstacle`` (nearer an
            obstacle than the problem's ``clearance_margin``).
        path: ``(N + 1 - k, n)`` the reduced arm's motion from the lock on, up to the last
            sample reached.
    """

    survives: bool
    first_failing: int
    first_failing_time: float
    max_task_error: float
    reason: str
    path: FloatArray


class ReducedArmIK:
    """Damped-least-squares inverse kinematics of an arm with some joints frozen (one
    ``MjData`` of its own: one instance per thread)."""

    def __init__(self, problem: ReachProblem) -> None:
        self.problem = problem
        self.kin = problem.kinematics
        self.data = mujoco.MjData(self.kin.model)
        self.data.qpos[:] = self.kin.model.qpos0
        self.rows = np.asarray(self.kin.task.rows)
        self._quat = np.empty(4)
        self.mid = 0.5 * (problem.lower + problem.upper)
        self.half = 0.5 * (problem.upper - problem.lower)

    def error_jacobian(self, q: FloatArray, k: int) -> tuple[FloatArray, FloatArray]:
        """Task error ``S [(p* - p)/L; e_o]`` ``(m,)`` at sample ``k`` and the task Jacobian ``(m, n)``."""
        kin, d, pr = self.kin, self.data, self.problem
        kin.set_q(d, q)
        p = d.site_xpos[kin.site_id]
        mujoco.mju_mat2Quat(self._quat, d.site_xmat[kin.site_id])
        e6 = np.concatenate([(pr.positions[k] - p) / kin.scale, orientation_error(pr.quats[k], self._quat)])
        return e6[self.rows], kin.jacobian(d)

    def solve(self, q: FloatArray, free: NDArray[np.bool_], k: int, *,
              nullspace: FloatArray | None = None) -> tuple[FloatArray | None, float]:
        """``q`` with its ``free`` joints moved onto sample ``k``: ``(solution or None, residual)``.

        ``nullspace`` (``(n,)``, rad) is a step asked for in the free joints' null space at the
        first iteration (the planner's self-motion samples, the continuation's drift); the
        later iterations are plain Newton steps."""
        pr = self.problem
        qq = np.clip(np.asarray(q, dtype=np.float64).copy(), pr.lower, pr.upper)
        prev = math.inf
        err = math.inf
        for it in range(_ITERS):
            e, J = self.error_jacobian(qq, k)
            err = float(np.linalg.norm(e))
            if err <= pr.tol and (it > 0 or nullspace is None):
                return qq, err
            if it >= 10 and err > 0.7 * prev:  # stalled: out of reach or pressed on a limit
                return None, err
            prev = err
            Jf = J[:, free]
            A = Jf @ Jf.T + 1e-10 * np.eye(Jf.shape[0])
            step = Jf.T @ np.linalg.solve(A, e)
            if it == 0 and nullspace is not None:
                z = np.asarray(nullspace, dtype=np.float64)[free]
                step += z - Jf.T @ np.linalg.solve(A, Jf @ z)
            norm = float(np.linalg.norm(step))
            if norm > 0.5:
                step *= 0.5 / norm
            qq[free] = np.clip(qq[free] + step, pr.lower[free], pr.upper[free])
        return None, err

    def drift(self, q: FloatArray, free: NDArray[np.bool_], k: int, budget: float) -> FloatArray:
        """``(n,)`` the continuation's self-motion step at ``q`` (on sample ``k``): away from
        the joint limits (``-s_j^7``, ``s_j = (q_j - mid_j) / half_j``) and up the gradient of
        ``log det(J_F J_F^T)`` (the reduced arm's manipulability: away from the boundary of
        what it can reach), of norm at most ``budget`` rad; zero on the locked joints."""
        kin, d = self.kin, self.data
        kin.set_q(d, q)
        J6 = kin.spatial_jacobian(d)
        J = kin.task_jacobian(J6)
        Jf = J[:, free]
        z = np.zeros(q.size)
        if Jf.shape[1] > Jf.shape[0]:
            H = kin.task_hessian(J6)[np.ix_(free, np.arange(J.shape[0]), free)]  # (f, m, f)
            W = np.linalg.solve(Jf @ Jf.T + 1e-10 * np.eye(Jf.shape[0]), Jf)  # A^-1 J_F
            g = 2.0 * np.einsum("ac,kac->k", W, H)
            gn = float(np.linalg.norm(g))
            if gn > 1e-12:
                z[free] = g / gn
        s = (q[free] - self.mid[free]) / self.half[free]
        z[free] -= 4.0 * s**7
        zn = float(np.linalg.norm(z))
        return z * (budget / zn) if zn > budget else z


def _free(n: int, joint: int) -> NDArray[np.bool_]:
    free = np.ones(n, dtype=bool)
    free[joint] = False
    return free


def lock_survives(problem: ReachProblem, q_at_lock: ArrayLike, joint: int, k: int, *,
                  ik: ReducedArmIK | None = None) -> LockVerdict:
    """Whether the arm, in ``q_at_lock`` at sample ``k`` when joint ``joint`` locks there
    (``q_joint = q_at_lock[joint]`` from then on), can follow samples ``k + 1 .. N`` with the
    other joints (the module docstring says how, and what the verdict means).

    Args:
        problem: the path samples and bounds.
        q_at_lock: ``(n,)`` the configuration at the lock (rad); it is first projected onto
            sample ``k`` with the other joints (a configuration a little off the path, as a
            simulated arm is, is allowed; one that cannot be projected fails at ``k``).
        joint: index of the locked joint (0-based, the arm's order).
        k: the sample of the lock (0 .. N; a lock at the last sample survives when the arm
            is there).
        ik: a solver to reuse (batch calls); None makes one.

    Raises:
        DimensionError: ``q_at_lock`` of the wrong length or not finite.
        InputError: ``joint`` or ``k`` out of range.
    """
    n, last = problem.n, problem.samples - 1
    q = problem.kinematics.check_q(q_at_lock, source="q_at_lock")
    if not 0 <= int(joint) < n:
        raise InputError(f"joint index must be in 0..{n - 1}, got {joint}", field="joint")
    if not 0 <= int(k) <= last:
        raise InputError(f"sample index must be in 0..{last}, got {k}", field="k")
    solver = ik or ReducedArmIK(problem)
    free = _free(n, int(joint))
    cur, err = solver.solve(q, free, int(k))
    if cur is None:
        return LockVerdict(False, int(k), float(problem.times[k]), err, "unreachable", q[None, :].copy())
    best: LockVerdict | None = None
    redundant = int(free.sum()) > problem.kinematics.m  # else no self-motion: every drift is the same continuation
    for share in problem.drifts if redundant else problem.drifts[:1]:
        v = _continue(problem, solver, cur, err, free, int(k), share)
        if v.survives:
            return v
        if best is None or v.first_failing > best.first_failing:
            best = v
    assert best is not None
    return best


def _continue(problem: ReachProblem, solver: ReducedArmIK, cur: FloatArray, err: float, free: NDArray[np.bool_],
              k: int, share: float) -> LockVerdict:
    """One continuation of the reduced arm from ``cur`` (on sample ``k``), with drift ``share``."""
    out = [cur]
    worst = err
    for j in range(k + 1, problem.samples):
        bound = problem.step_bound(j - 1)
        z = solver.drift(cur, free, j - 1, share * float(np.min(bound))) if share > 0 else None
        nxt, err = solver.solve(cur, free, j, nullspace=z)
        if nxt is None:
            return LockVerdict(False, j, float(problem.times[j]), max(worst, err), "unreachable", np.array(out))
        move = np.abs(nxt - cur)
        if np.any(move > bound):
            why = "jump" if np.any(move > problem.max_jump) else "speed"
            return LockVerdict(False, j, float(problem.times[j]), max(worst, err), why, np.array(out))
        if problem.blocked(nxt):
            return LockVerdict(False, j, float(problem.times[j]), max(worst, err), "obstacle", np.array(out))
        worst = max(worst, err)
        out.append(nxt)
        cur = nxt
    return LockVerdict(True, -1, math.nan, worst, "", np.array(out))


class SurvivalMap(NamedTuple):
    """The verdicts of every ``(joint, instant)`` lock of one motion (:func:`survival_map`).

    Attributes:
        joints: ``(J,)`` the locked joints checked (indices into the arm's joints).
        instants: ``(K,)`` the lock samples checked (indices into ``problem.times``).
        times: ``(K,)`` their times (s).
        survives: ``(J, K)`` bool, the lock of ``joints[a]`` at ``instants[b]`` survives.
        first_failing: ``(J, K)`` int, the first sample out of reach (-1: survives).
        max_task_error: ``(J, K)`` the largest task error of each continuation (task units).
        reasons: ``J x K`` nested tuple of reasons ("" where it survives).
    """

    joints: NDArray[np.int64]
    instants: NDArray[np.int64]
    times: FloatArray
    survives: NDArray[np.bool_]
    first_failing: NDArray[np.int64]
    max_task_error: FloatArray
    reasons: tuple[tuple[str, ...], ...]

    @property
    def fraction(self) -> float:
        """The share of the checked locks that survive."""
        return float(self.survives.mean()) if self.survives.size else math.nan


def survival_map(problem: ReachProblem, motion: ArrayLike, *, joints: Sequence[int] | None = None,
                 instants: Sequence[int] | None = None) -> SurvivalMap:
    """Every ``(joint, instant)`` lock of a nominal motion (the batch form of :func:`lock_survives`).

    This is the signature the risk map and the planner use; it stays stable.

    Args:
        problem: the path samples and bounds (:func:`build_reach_problem`).
        motion: ``(N + 1, n)`` the nominal motion ``q(t_k)`` at the problem's samples (rad),
            e.g. a simulated run's joint angles at ``problem.times``.
        joints: the joints whose lock is checked (indices; None: all).
        instants: the lock samples checked (indices into ``problem.times``; None: all).

    Returns:
        the :class:`SurvivalMap`; entry ``[a, b]`` is
        ``lock_survives(problem, motion[instants[b]], joints[a], instants[b])``.

    Raises:
        DimensionError: ``motion`` not of shape ``(N + 1, n)``.
        InputError: a joint or instant out of range.
    """
    Q = np.asarray(motion, dtype=np.float64)
    if Q.shape != (problem.samples, problem.n):
        raise DimensionError(f"motion must be ({problem.samples}, {problem.n}) (samples x joints), got {Q.shape}",
                             field="motion")
    js = np.arange(problem.n) if joints is None else np.asarray(list(joints), dtype=np.int64)
    ks = np.arange(problem.samples) if instants is None else np.asarray(list(instants), dtype=np.int64)
    ik = ReducedArmIK(problem)
    ok = np.zeros((js.size, ks.size), dtype=bool)
    first = np.full((js.size, ks.size), -1, dtype=np.int64)
    errs = np.zeros((js.size, ks.size))
    reasons: list[tuple[str, ...]] = []
    for a, j in enumerate(js):
        row = []
        for b, k in enumerate(ks):
            v = lock_survives(problem, Q[int(k)], int(j), int(k), ik=ik)
            ok[a, b], first[a, b], errs[a, b] = v.survives, v.first_failing, v.max_task_error
            row.append(v.reason)
        reasons.append(tuple(row))
    return SurvivalMap(js, ks, problem.times[ks], ok, first, errs, tuple(reasons))
