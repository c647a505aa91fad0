"""The failure-tolerant planner: the nominal motion along the whole path that survives the
most single locks (Jamisola, Maciejewski and Roberts' failure-tolerant path planning, over
a sampled self-motion manifold).

Given the path at samples ``x_0 .. x_N`` (a :class:`~ftcontrol.planning.oracle.ReachProblem`)
and the arm's start ``q_0`` (the simulation's start configuration: the plan starts where the
arm is), the planner builds layers ``V_0 = {q_0}, V_1, .., V_N`` of configurations on the
path (``f(q) = x_k`` for ``q in V_k``) and picks one per layer:

1. **Sampling the self-motion manifold.** First, *attractors*: at every ``attractor_every``-th
   layer, ``attractor_draws`` solutions of the inverse kinematics from uniform draws within
   the limits (the manifold sampled globally), scored as in 2.; the ``attractors`` best of
   each layer are kept. Then layer ``k + 1`` is grown from the kept nodes of layer ``k``: each
   node's minimum-norm continuation onto ``x_{k+1}``, ``2 (n - m)`` continuations that first
   step along a null-space direction ``+-b_j`` (an orthonormal basis of the null space of
   ``J(q)``) and one towards each attractor ``a`` (the step ``P (a - q)``, ``P = B B^T``), each
   step scaled to at most 0.8 of the speed budget ``speed dt``. Of these, at most
   ``candidates`` are kept: the nominal's child, the best of each attractor's *lane* (the
   nodes heading for it), the best by their parent's value up to half, the rest spread out
   (farthest-point selection), so that the layer covers the manifold the speed limits can
   reach and keeps a way towards every attractor.
2. **Scoring.** At every ``lock_every``-th layer (the *lock instants*) each node ``q`` is scored
   by the oracle: ``s(q) = #{i : lock_survives(problem, q, i, k).survives}``, the joints whose
   lock there leaves the rest of the path reachable (other layers score 0).
3. **Links.** Node ``a in V_k`` links to ``b in V_{k+1}`` when ``|b_i - a_i| <= min(max_jump,
   speed_i dt_k)`` for every joint (the speed limits allow the move; no slack: the controller
   must track it; :meth:`~ftcontrol.planning.oracle.ReachProblem.link_bound`).
4. **Dynamic programming over the layers.** ``value(b) = s(b) + max_{a -> b} value(a)``, ties
   broken by the smaller accumulated squared motion ``sum ||b - a||^2``; the plan is the
   back-tracked path of the best last node. It is optimal over the sampled graph (not over
   the manifold: the samples are the approximation).

**Seed lanes.** The nominal motions of local strategies (``seeds``, by default ``min-norm``
and ``relative-maximin``: :data:`DEFAULT_SEEDS`; each the strategy's run of the scenario
without failures from the same ``q_0``, :func:`ftcontrol.sim.simulation.seed_motions`) are given to
:func:`plan_motion` as :class:`SeedMotion` records. At every layer ``k >= 1`` each seed's
``q(t_k)`` (linear between its control steps), projected onto ``x_k`` by the same Newton
iteration (a correction of the tracking error: under 1 mrad on the default scenario), is
added to ``V_k`` beyond the selection, scored like every node and linked by the same test 3. (no exception for
seeds). Its children are grown like any node's, so the plan can also leave a seed or join it.

**Guarantee.** The minimum-norm nominal (the continuation of ``q_0`` with no self-motion)
is always in the graph (its nodes are the first children), and so is every seed whose
samples all project onto the path and whose consecutive samples all pass the link test
(``FTPlan.seed_linked``); the DP is exact over the graph, so the plan's score is at least the
nominal's and at least each linked seed's score, on the planner's lock instants, by the same
oracle: ``score >= max(nominal_score, max_s seed_scores[s])``. (A seed that is not linked,
because its run left the path or moved faster than a link allows between two samples,
still lends its nodes but carries no guarantee; :attr:`FTPlan.seed_linked` says which.)
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ftcontrol.errors import InputError
from ftcontrol.planning.oracle import ReachProblem, ReducedArmIK, lock_survives

__all__ = ["DEFAULT_SEEDS", "PLAN_SEARCH", "FTPlan", "PlanSettings", "SeedMotion", "plan_motion"]

FloatArray = NDArray[np.float64]

Progress = Callable[[int, int], None]
"""``progress(done, total)``: layers done of the total."""

DEFAULT_SEEDS = ("min-norm", "relative-maximin")
"""The local strategies whose nominal motions the planner searches by default (seed lanes)."""


class SeedMotion(NamedTuple):
    """A seed lane's source: a local strategy's nominal motion (its run without failures).

    Attributes:
        t: ``(T,)`` increasing times (s).
        q: ``(T, n)`` joint angles at ``t`` (rad).
    """

    t: FloatArray
    q: FloatArray

    def at(self, times: FloatArray) -> FloatArray:
        """``(len(times), n)`` the motion at ``times`` (linear between samples, held beyond)."""
        return np.stack([np.interp(times, self.t, self.q[:, j]) for j in range(self.q.shape[1])], axis=1)


@dataclass(frozen=True)
class PlanSettings:
    """How densely the planner samples (see the module docstring).

    Attributes:
        samples: ``N``, path intervals (layers ``0 .. N``).
        candidates: nodes kept per layer; None: 8 per degree of redundancy ``n - m``, at most 24
            (the self-motion manifold has ``n - m`` dimensions), :meth:`kept`.
        lock_every: a lock instant every this many layers.
        attractor_every: a layer of attractors every this many layers.
        attractor_draws: inverse-kinematics draws per attractor layer.
        attractors: attractors kept per attractor layer (the best scored).
        seed: seeds the attractors' draws (the search is otherwise deterministic).
        seeds: the local strategies whose nominal motions are searched as seed lanes (module
            docstring); the callers that run the scenario (:mod:`ftcontrol.planning.cache`,
            ``ftcontrol plan``) run them and pass them to :func:`plan_motion`.
    """

    samples: int = 48
    candidates: int | None = None
    lock_every: int = 2
    attractor_every: int = 6
    attractor_draws: int = 24
    attractors: int = 2
    seed: int = 0
    seeds: tuple[str, ...] = DEFAULT_SEEDS

    def __post_init__(self) -> None:
        if not isinstance(self.seeds, tuple) or not all(isinstance(x, str) and x for x in self.seeds):
            raise InputError(f"must be a tuple of strategy names, got {self.seeds!r}", field="seeds")
        if "ft-plan" in self.seeds:  # its nominal is this plan
            raise InputError("ft-plan cannot seed its own plan (name local strategies)", field="seeds")
        for name, low in (("samples", 1), ("candidates", 1), ("lock_every", 1), ("attractor_every", 1),
                          ("attractor_draws", 0), ("attractors", 0)):
            v = getattr(self, name)
            if name == "candidates" and v is None:
                continue
            if not isinstance(v, int) or v < low:
                raise InputError(f"must be an integer >= {low}, got {v!r}", field=name)


    def kept(self, redundancy: int) -> int:
        """The nodes kept per layer for an arm with ``redundancy = n - m``."""
        return self.candidates if self.candidates is not None else min(24, 8 * max(1, redundancy))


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
        planning_time: wall-clock seconds the plan took (with the seed runs when
            :func:`~ftcontrol.planning.cache.plan_for` ran them).
        settings: the search settings (``candidates`` resolved for the arm).
        nodes: configurations sampled over every layer.
        seed_q: per seed lane, ``(N + 1, n)`` its motion as searched (projected onto the path;
            NaN from the first sample that does not project).
        seed_survives: per seed lane, ``(n, K)`` its verdicts (False where not on the path).
        seed_linked: per seed lane, whether every sample projects and every link passes (the
            plan's guarantee covers exactly these).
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
    seed_q: dict[str, FloatArray] = field(default_factory=dict)
    seed_survives: dict[str, NDArray[np.bool_]] = field(default_factory=dict)
    seed_linked: dict[str, bool] = field(default_factory=dict)

    @property
    def seed_scores(self) -> dict[str, int]:
        """Locks each seed lane survives (same instants, same oracle)."""
        return {k: int(v.sum()) for k, v in self.seed_survives.items()}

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
            "settings": dataclasses.asdict(self.settings),
            "nodes": self.nodes,
            "seeds": {name: {"score": int(self.seed_survives[name].sum()), "linked": self.seed_linked[name],
                             "survives": self.seed_survives[name].astype(int).tolist(),
                             "q": [[None if not math.isfinite(x) else float(x) for x in row] for row in q]}
                      for name, q in self.seed_q.items()},
        }


@dataclass
class _Layer:
    q: FloatArray  # (M, n)
    lane: NDArray[np.int64]  # (M,) the attractor each node heads for (-1: none)
    value: FloatArray  # (M,) DP value
    motion: FloatArray  # (M,) accumulated squared motion (tie-break)
    back: NDArray[np.int64]  # (M,) DP predecessor
    score: NDArray[np.int64]  # (M,) locks survived here
    survives: NDArray[np.bool_]  # (M, n)
    seed: NDArray[np.int64]  # (M,) the seed lane a node is a sample of (-1: none)


def _null_basis(J: FloatArray) -> FloatArray:
    """``(n, n - rank)`` an orthonormal basis of the null space of ``J`` (SVD)."""
    _, s, vt = np.linalg.svd(J)
    rank = int(np.sum(s > 1e-9 * max(1.0, float(s[0]) if s.size else 1.0)))
    return vt[rank:].T  # type: ignore[no-any-return]


def _attractors(problem: ReachProblem, ik: ReducedArmIK, settings: PlanSettings) -> FloatArray:
    """``(A, n)`` configurations the search steers towards: at every ``attractor_every``-th
    layer, ``attractor_draws`` inverse-kinematics solutions from uniform draws within the
    limits, scored by the oracle at that layer; the ``attractors`` best of each (ties: the
    first drawn)."""
    rng = np.random.default_rng(settings.seed)
    every = np.ones(problem.n, dtype=bool)
    out = []
    for k in range(settings.attractor_every, problem.samples - 1, settings.attractor_every):
        sols = []
        for _ in range(settings.attractor_draws):
            sol, _ = ik.solve(rng.uniform(problem.lower, problem.upper), every, k)
            if sol is not None:
                sols.append(sol)
        if not sols:
            continue
        scores = np.array([_score(problem, ik, q, k).sum() for q in sols])
        for i in np.argsort(-scores, kind="stable")[: settings.attractors]:
            out.append(sols[int(i)])
    return np.array(out).reshape(-1, problem.n)


def _directions(ik: ReducedArmIK, problem: ReachProblem, q: FloatArray, k: int, attractors: FloatArray,
                bound: FloatArray) -> list[tuple[int, FloatArray | None]]:
    """``(lane, null-space step)`` pairs from ``q`` at layer ``k``: none (minimum norm), the
    null-space basis both ways, and towards each attractor, each at the speed budget."""
    _, J = ik.error_jacobian(q, k)
    basis = _null_basis(J)
    out: list[tuple[int, FloatArray | None]] = [(-1, None)]
    for j in range(basis.shape[1]):
        for sgn in (1.0, -1.0):
            out.append((-1, sgn * basis[:, j]))
    P = basis @ basis.T
    for a, target in enumerate(attractors):
        out.append((a, P @ (target - q)))
    scaled: list[tuple[int, FloatArray | None]] = [out[0]]
    for lane, d in out[1:]:
        assert d is not None
        peak = float(np.max(np.abs(d) / bound))
        if peak > 1e-9:
            scaled.append((lane, d * min(1.0, 0.8 / peak) if lane >= 0 else d * (0.8 / peak)))
    return scaled


def _children(ik: ReducedArmIK, problem: ReachProblem, q: FloatArray, k: int,
              attractors: FloatArray) -> list[tuple[int, FloatArray]]:
    """``(lane, configuration)`` on sample ``k + 1`` reached from ``q`` (on sample ``k``)
    within the speed limits: the minimum-norm continuation first, then one per direction."""
    every = np.ones(problem.n, dtype=bool)
    bound = problem.link_bound(k)
    out = []
    for lane, d in _directions(ik, problem, q, k, attractors, bound):
        sol, _ = ik.solve(q, every, k + 1, nullspace=d)
        if sol is not None and np.all(np.abs(sol - q) <= bound) and not problem.blocked(sol):  # obstacles kept clear
            out.append((lane, sol))
    return out


def _select(cands: FloatArray, lanes: NDArray[np.int64], inherited: FloatArray, keep: int) -> NDArray[np.int64]:
    """Indices of at most ``keep`` candidates: the first (the nominal's child), the best of
    each lane by inherited value, then the best by value, then farthest-point spread."""
    m = cands.shape[0]
    if m <= keep:
        return np.arange(m)
    order = [int(i) for i in np.lexsort((np.arange(m), -inherited))]
    chosen = [0]
    for lane in np.unique(lanes[lanes >= 0]):
        best = next(i for i in order if lanes[i] == lane)
        if best not in chosen and len(chosen) < keep:
            chosen.append(best)
    target = min(keep, max(len(chosen), keep // 2))
    for i in order:
        if len(chosen) >= target:
            break
        if i not in chosen:
            chosen.append(i)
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
    key = np.where(ok, value * 1e6 - np.where(np.isfinite(motion), motion, 0.0), -np.inf)
    best = np.argmax(key, axis=1)
    rows = np.arange(q.shape[0])
    return value[rows, best], motion[rows, best], best.astype(np.int64)


def _grow(problem: ReachProblem, ik: ReducedArmIK, prev: _Layer, k: int, settings: PlanSettings,
          attractors: FloatArray, lock: bool, seeds: FloatArray) -> _Layer:
    """Layer ``k + 1`` from layer ``k``: children, selection, the seed lanes' samples
    (``seeds``: ``(S, n)`` at sample ``k + 1``, NaN rows where off the path), scores, links."""
    cands, lanes, parents = [], [], []
    order = [0] + [int(a) for a in np.argsort(-prev.value, kind="stable") if a != 0]  # the nominal's node first
    for a in order:
        for lane, c in _children(ik, problem, prev.q[a], k, attractors):
            cands.append(c)
            lanes.append(lane if lane >= 0 else int(prev.lane[a]))
            parents.append(a)
    on = [s for s in range(seeds.shape[0]) if np.all(np.isfinite(seeds[s]))]
    if not cands and not on:
        raise _NoMotion(k + 1)
    n = problem.n
    Q = np.array(cands).reshape(-1, n)
    lane_arr = np.asarray(lanes, dtype=np.int64)
    if cands:
        par = np.asarray(parents, dtype=np.int64)
        sel = _select(Q, lane_arr, prev.value[par], settings.kept(problem.n - problem.kinematics.m))
        Q, lane_arr = Q[sel], lane_arr[sel]
    seed_arr = np.concatenate([np.full(Q.shape[0], -1, dtype=np.int64), np.asarray(on, dtype=np.int64)])
    Q = np.concatenate([Q, seeds[on].reshape(-1, n)])
    lane_arr = np.concatenate([lane_arr, np.full(len(on), -1, dtype=np.int64)])
    surv = np.array([_score(problem, ik, q, k + 1) for q in Q]) if lock else np.zeros((Q.shape[0], n), dtype=bool)
    score = surv.sum(axis=1).astype(np.int64)
    value, motion, back = _link(prev, Q, problem.link_bound(k))
    return _Layer(Q, lane_arr, value + score, motion, back, score, surv, seed_arr)


class _NoMotion(Exception):
    def __init__(self, k: int) -> None:
        super().__init__(k)
        self.k = k


def plan_motion(problem: ReachProblem, q0: ArrayLike, settings: PlanSettings = PLAN_SEARCH, *,
                progress: Progress | None = None, seeds: Mapping[str, SeedMotion] | None = None) -> FTPlan:
    """Plan the nominal motion from ``q0`` along ``problem``'s samples (module docstring).

    The plan's score is at least the minimum-norm nominal's and at least each linked seed
    lane's (module docstring, *Guarantee*).

    Args:
        problem: the path at ``settings.samples + 1`` samples (build it with that many).
        q0: ``(n,)`` the start configuration (rad); projected onto the first sample.
        settings: the search settings.
        progress: called with ``(layers done, layers)`` after each layer.
        seeds: the seed lanes' motions by strategy name (runs from ``q0``; the lanes start at
            the plan's start, the seeds' own samples from ``t_1`` on). None: no seed lanes.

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
    names = tuple(seeds or {})
    lanes = _seed_lanes(problem, ik, start, [seeds[x] for x in names] if seeds else [])
    attractors = _attractors(problem, ik, settings)
    layers = [_Layer(start[None, :], np.full(1, -1, dtype=np.int64), np.array([float(s0.sum())]), np.zeros(1),
                     np.zeros(1, dtype=np.int64), np.array([int(s0.sum())]), s0[None, :], np.full(1, -1, dtype=np.int64))]
    total = problem.samples - 1
    try:
        for k in range(total):
            layers.append(_grow(problem, ik, layers[-1], k, settings, attractors,
                                lock=(k + 1) % settings.lock_every == 0, seeds=lanes[:, k + 1]))
            if progress is not None:
                progress(k + 1, total)
    except _NoMotion as exc:
        raise InputError(f"the arm cannot follow the path from its start within its limits (sample {exc.k} of "
                         f"{total} is out of reach)", field="q0") from None
    return _result(problem, layers, locks, settings, time.perf_counter() - t0, names, lanes)


def _seed_lanes(problem: ReachProblem, ik: ReducedArmIK, start: FloatArray, motions: list[SeedMotion]) -> FloatArray:
    """``(S, N + 1, n)`` the seed lanes: sample 0 the plan's start, sample ``k`` the motion at
    ``t_k`` projected onto ``x_k`` (Newton from it); NaN from the first sample that does not
    project or comes nearer an obstacle than the margin (the lane ends there)."""
    every = np.ones(problem.n, dtype=bool)
    out = np.full((len(motions), problem.samples, problem.n), np.nan)
    for s, motion in enumerate(motions):
        raw = motion.at(problem.times)
        out[s, 0] = start
        for k in range(1, problem.samples):
            sol, _ = ik.solve(raw[k], every, k)
            if sol is None or problem.blocked(sol):
                break
            out[s, k] = sol
    return out


def _result(problem: ReachProblem, layers: list[_Layer], locks: NDArray[np.int64], settings: PlanSettings,
            elapsed: float, names: tuple[str, ...] = (), lanes: FloatArray | None = None) -> FTPlan:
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
    resolved = dataclasses.replace(settings, candidates=settings.kept(problem.n - problem.kinematics.m))
    seed_q, seed_surv, seed_linked = {}, {}, {}
    for s, name in enumerate(names):
        assert lanes is not None
        lane = lanes[s]
        surv_s = np.zeros((problem.samples, problem.n), dtype=bool)
        for k, layer in enumerate(layers):
            hit = np.flatnonzero(layer.seed == s) if k else np.zeros(1, dtype=np.int64)
            if hit.size:
                surv_s[k] = layer.survives[int(hit[0])]
        seed_q[name] = lane.copy()
        seed_surv[name] = surv_s[locks].T
        seed_linked[name] = bool(np.all(np.isfinite(lane)) and all(
            np.all(np.abs(lane[k + 1] - lane[k]) <= problem.link_bound(k) + 1e-12) for k in range(problem.samples - 1)))
    return FTPlan(problem.times.copy(), q, locks, plan_surv, nominal_q, nominal_surv, elapsed, resolved, nodes,
                  seed_q, seed_surv, seed_linked)
