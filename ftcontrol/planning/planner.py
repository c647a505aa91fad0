"""The failure-tolerant planner: the nominal motion along the whole path that survives the
most single locks (Jamisola, Maciejewski and Roberts' failure-tolerant path planning, over
a sampled self-motion manifold).

Given the path at samples ``x_0 .. x_N`` (a :class:`~ftcontrol.planning.oracle.ReachProblem`)
and the arm's start ``q_0`` (the simulation's start configuration: the plan starts where the
arm is), the planner builds layers ``V_0 = {q_0}, V_1, .., V_N`` of configurations on the
path (``f(q) = x_k`` for ``q in V_k``) and picks one per layer:

1. **Sampling the self-motion manifold.** Layer ``k + 1`` is grown from the kept nodes of
   layer ``k``: each node's minimum-norm continuation onto ``x_{k+1}`` and ``2 (n - m)``
   continuations that first step along a null-space direction ``+-b_j`` (an orthonormal basis
   of the null space of ``J(q)``, scaled to the speed budget ``speed dt``). Of these, at most
   ``candidates`` are kept: half by the best value of their parent, the rest spread out
   (farthest-point selection), so the layer covers the manifold the speed limits can reach.
2. **Scoring.** At every ``lock_every``-th layer (the *lock instants*) each node ``q`` is scored
   by the oracle: ``s(q) = #{i : lock_survives(problem, q, i, k).survives}``, the joints whose
   lock there leaves the rest of the path reachable (other layers score 0).
3. **Links.** Node ``a in V_k`` links to ``b in V_{k+1}`` when ``|b_i - a_i| <= speed_i dt_k``
   for every joint (the speed limits allow the move; no slack: the controller must track it).
4. **Dynamic programming over the layers.** ``value(b) = s(b) + max_{a -> b} value(a)``, ties
   broken by the smaller accumulated squared motion ``sum ||b - a||^2``; the plan is the
   back-tracked path of the best last node. It is optimal over the sampled graph (not over
   the manifold: the samples are the approximation).

The minimum-norm nominal (the continuation of ``q_0`` with no self-motion) is always in the
graph (its nodes are the first children), so the plan scores at least as well as it does.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ftcontrol.errors import InputError
from ftcontrol.planning.oracle import ReachProblem, ReducedArmIK, lock_survives

__all__ = ["PLAN_SEARCH", "FTPlan", "PlanSettings", "plan_motion"]

FloatArray = NDArray[np.float64]

Progress = Callable[[int, int], None]
"""``progress(done, total)``: layers done of the total."""


@dataclass(frozen=True)
class PlanSettings:
    """How densely the planner samples (see the module docstring).

    Attributes:
        samples: ``N``, path intervals (layers ``0 .. N``).
        candidates: nodes kept per layer.
        lock_every: a lock instant every this many layers.
        seed: seeds the tie-breaking draws (the search is otherwise deterministic).
    """

    samples: int = 48
    candidates: int = 12
    lock_every: int = 2
    seed: int = 0

    def __post_init__(self) -> None:
        for name, low in (("samples", 1), ("candidates", 1), ("lock_every", 1)):
            v = getattr(self, name)
            if not isinstance(v, int) or v < low:
                raise InputError(f"must be an integer >= {low}, got {v!r}", field=name)


PLAN_SEARCH = PlanSettings()
"""The settings the simulation plans ``ft-plan`` with (and ``ftcontrol plan`` by default)."""


@dataclass(frozen=True)
class FTPlan:
    """A planned nominal motion and what it survives.

    Attributes:
        times: ``(N + 1,)`` sample times (s).
        q: ``(N + 1, n)`` the planned motion (rad).
        lock_instants: ``(K,)`` the layers scored (indices into ``times``).
        survives: ``(n, K)`` bool, the plan's lock of joint ``i`` at ``lock_instants[b]`` survives.
        nominal_q: ``(N + 1, n)`` the minimum-norm nominal (the continuation of ``q_0``).
        nominal_survives: ``(n, K)`` the same verdicts for the nominal.
        planning_time: wall-clock seconds the plan took.
        settings: the search settings.
        nodes: configurations sampled over every layer.
    """

    times: FloatArray
    q: FloatArray
    lock_instants: NDArray[np.int64]
    survives: NDArray[np.bool_]
    nominal_q: FloatArray
    nominal_survives: NDArray[np.bool_]
    planning_time: float
    settings: PlanSettings = field(default_factory=PlanSettings)
    nodes: int = 0

    @property
    def score(self) -> int:
        """Locks the plan survives (over the joints and the lock instants)."""
        return int(self.survives.sum())

    @property
    def nominal_score(self) -> int:
        """Locks the minimum-norm nominal survives."""
        return int(self.nominal_survives.sum())

    @property
    def locks(self) -> int:
        """Locks checked per motion (``n * K``)."""
        return int(self.survives.size)

    def at(self, t: float) -> tuple[FloatArray, FloatArray]:
        """The planned ``q(t)`` (rad, linear between samples; held after the end) and its
        velocity (rad/s, the slope of that segment; 0 after the end)."""
        ts = self.times
        if t >= ts[-1]:
            return self.q[-1].copy(), np.zeros(self.q.shape[1])
        k = max(0, min(int(np.searchsorted(ts, t, side="right")) - 1, ts.size - 2))
        dt = ts[k + 1] - ts[k]
        u = (max(t, 0.0) - ts[k]) / dt
        return self.q[k] + u * (self.q[k + 1] - self.q[k]), (self.q[k + 1] - self.q[k]) / dt

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict (radians, seconds)."""
        return {
            "times": self.times.tolist(), "q": self.q.tolist(), "score": self.score, "locks": self.locks,
            "nominal_score": self.nominal_score, "planning_time": self.planning_time,
            "lock_instants": self.lock_instants.tolist(), "survives": self.survives.astype(int).tolist(),
            "nominal_q": self.nominal_q.tolist(), "nominal_survives": self.nominal_survives.astype(int).tolist(),
            "settings": {"samples": self.settings.samples, "candidates": self.settings.candidates,
                         "lock_every": self.settings.lock_every, "seed": self.settings.seed},
            "nodes": self.nodes,
        }


@dataclass
class _Layer:
    q: FloatArray  # (M, n)
    parent: NDArray[np.int64]  # (M,) the node of the previous layer it came from
    value: FloatArray  # (M,) DP value
    motion: FloatArray  # (M,) accumulated squared motion (tie-break)
    back: NDArray[np.int64]  # (M,) DP predecessor
    score: NDArray[np.int64]  # (M,) locks survived here
    survives: NDArray[np.bool_]  # (M, n)


def _null_basis(J: FloatArray) -> FloatArray:
    """``(n, n - rank)`` an orthonormal basis of the null space of ``J`` (SVD)."""
    _, s, vt = np.linalg.svd(J)
    rank = int(np.sum(s > 1e-9 * max(1.0, float(s[0]) if s.size else 1.0)))
    return vt[rank:].T  # type: ignore[no-any-return]


def _children(ik: ReducedArmIK, problem: ReachProblem, q: FloatArray, k: int) -> list[FloatArray]:
    """Configurations on sample ``k + 1`` reached from ``q`` (on sample ``k``) within the speed
    limits: the minimum-norm continuation first, then one per null-space direction."""
    every = np.ones(problem.n, dtype=bool)
    bound = problem.step_bound(k) / problem.speed_slack
    out = []
    _, J = ik.error_jacobian(q, k)
    basis = _null_basis(J)
    dirs: list[FloatArray | None] = [None]
    scale = float(np.min(np.where(np.isfinite(bound), bound, problem.max_jump)))
    for j in range(basis.shape[1]):
        for sgn in (1.0, -1.0):
            dirs.append(sgn * 0.8 * scale * basis[:, j] / max(float(np.max(np.abs(basis[:, j]))), 1e-12))
    for d in dirs:
        sol, _ = ik.solve(q, every, k + 1, nullspace=d)
        if sol is not None and np.all(np.abs(sol - q) <= bound):
            out.append(sol)
    return out


def _select(cands: FloatArray, inherited: FloatArray, keep: int) -> NDArray[np.int64]:
    """Indices of at most ``keep`` candidates: the first (the nominal's child) and the best by
    inherited value, then farthest-point spread."""
    m = cands.shape[0]
    if m <= keep:
        return np.arange(m)
    order = np.lexsort((np.arange(m), -inherited))
    chosen = [0] + [int(i) for i in order if i != 0][: max(0, keep // 2 - 1)]
    dist = np.min(np.linalg.norm(cands[:, None, :] - cands[chosen][None, :, :], axis=2), axis=1)
    while len(chosen) < keep:
        i = int(np.argmax(dist))
        if dist[i] <= 1e-9:
            break
        chosen.append(i)
        dist = np.minimum(dist, np.linalg.norm(cands - cands[i], axis=1))
    return np.asarray(chosen, dtype=np.int64)


def _score(problem: ReachProblem, ik: ReducedArmIK, q: FloatArray, k: int) -> NDArray[np.bool_]:
    return np.array([lock_survives(problem, q, i, k, ik=ik).survives for i in range(problem.n)], dtype=bool)


def _link(prev: _Layer, q: FloatArray, bound: FloatArray) -> tuple[FloatArray, FloatArray, NDArray[np.int64]]:
    """DP step: per node of ``q``, the best linked predecessor's value, motion and index
    (value -inf where none links)."""
    diff = np.abs(q[:, None, :] - prev.q[None, :, :])  # (M, P, n)
    ok = np.all(diff <= bound + 1e-12, axis=2)
    step = np.sum((q[:, None, :] - prev.q[None, :, :]) ** 2, axis=2)
    value = np.where(ok, prev.value[None, :], -np.inf)
    motion = np.where(ok, prev.motion[None, :] + step, np.inf)
    # lexicographic best: the largest value, then the smallest motion
    key = value * 1e6 - np.where(np.isfinite(motion), motion, 0.0)
    key = np.where(ok, key, -np.inf)
    best = np.argmax(key, axis=1)
    rows = np.arange(q.shape[0])
    return value[rows, best], motion[rows, best], best.astype(np.int64)


def _grow(problem: ReachProblem, ik: ReducedArmIK, prev: _Layer, k: int, settings: PlanSettings,
          lock: bool) -> _Layer:
    """Layer ``k + 1`` from layer ``k``: children, selection, scores, links."""
    cands, parents = [], []
    order = [0] + [int(a) for a in np.argsort(-prev.value, kind="stable") if a != 0]  # the nominal's node first
    for a in order:
        for c in _children(ik, problem, prev.q[a], k):
            cands.append(c)
            parents.append(int(a))
    if not cands:
        raise _NoMotion(k + 1)
    Q = np.array(cands)
    par = np.asarray(parents, dtype=np.int64)
    sel = _select(Q, prev.value[par], settings.candidates)
    Q, par = Q[sel], par[sel]
    n = problem.n
    surv = np.array([_score(problem, ik, q, k + 1) for q in Q]) if lock else np.zeros((Q.shape[0], n), dtype=bool)
    score = surv.sum(axis=1).astype(np.int64)
    value, motion, back = _link(prev, Q, problem.step_bound(k) / problem.speed_slack)
    return _Layer(Q, par, value + score, motion, back, score, surv)


class _NoMotion(Exception):
    def __init__(self, k: int) -> None:
        super().__init__(k)
        self.k = k


def plan_motion(problem: ReachProblem, q0: ArrayLike, settings: PlanSettings = PLAN_SEARCH, *,
                progress: Progress | None = None) -> FTPlan:
    """Plan the nominal motion from ``q0`` along ``problem``'s samples (module docstring).

    Args:
        problem: the path at ``settings.samples + 1`` samples (build it with that many).
        q0: ``(n,)`` the start configuration (rad); projected onto the first sample.
        settings: the search settings.
        progress: called with ``(layers done, layers)`` after each layer.

    Raises:
        InputError: ``problem`` has another number of samples than ``settings.samples + 1``,
            or the arm cannot follow the path from ``q0`` at all (no layer can be reached).
    """
    t0 = time.perf_counter()
    if problem.samples != settings.samples + 1:
        raise InputError(f"the problem has {problem.samples} samples, the settings ask for {settings.samples + 1}",
                         field="samples")
    ik = ReducedArmIK(problem)
    every = np.ones(problem.n, dtype=bool)
    start, _ = ik.solve(problem.kinematics.check_q(q0, source="q0"), every, 0)
    if start is None:
        raise InputError("the start configuration does not reach the path's first sample", field="q0")
    locks = np.arange(0, problem.samples, settings.lock_every, dtype=np.int64)
    s0 = _score(problem, ik, start, 0)
    layers = [_Layer(start[None, :], np.zeros(1, dtype=np.int64), np.array([float(s0.sum())]), np.zeros(1),
                     np.zeros(1, dtype=np.int64), np.array([int(s0.sum())]), s0[None, :])]
    total = problem.samples - 1
    try:
        for k in range(total):
            layers.append(_grow(problem, ik, layers[-1], k, settings, lock=(k + 1) % settings.lock_every == 0))
            if progress is not None:
                progress(k + 1, total)
    except _NoMotion as exc:
        raise InputError(f"the arm cannot follow the path from its start within its limits (sample {exc.k} of "
                         f"{total} is out of reach)", field="q0") from None
    return _result(problem, layers, locks, settings, time.perf_counter() - t0)


def _result(problem: ReachProblem, layers: list[_Layer], locks: NDArray[np.int64], settings: PlanSettings,
            elapsed: float) -> FTPlan:
    """Back-track the DP and the nominal (first children) and assemble the plan."""
    last = layers[-1]
    key = np.where(np.isfinite(last.value), last.value * 1e6 - last.motion, -np.inf)
    node = int(np.argmax(key))
    if not math.isfinite(float(last.value[node])):
        raise InputError("no motion links the layers within the speed limits", field="samples")
    path, surv = [], []
    for layer in reversed(layers):
        path.append(layer.q[node])
        surv.append(layer.survives[node])
        node = int(layer.back[node])
    q = np.array(path[::-1])
    plan_surv = np.array(surv[::-1])[locks].T
    # the nominal: node 0 of every layer is the nominal's child (first child of the kept node 0)
    nominal_q = np.array([layer.q[0] for layer in layers])
    nominal_surv = np.array([layer.survives[0] for layer in layers])[locks].T
    nodes = int(sum(layer.q.shape[0] for layer in layers))
    return FTPlan(problem.times.copy(), q, locks, plan_surv, nominal_q, nominal_surv, elapsed, settings, nodes)
