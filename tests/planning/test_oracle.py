"""The reachability oracle (ftcontrol.planning.oracle) against independent truth: the
closed-form inverse kinematics of the planar 3R after a lock (tests/sim/test_ft_limits.py),
whose branches are exact, and the verdicts' own invariants."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import ROOT, SCENARIOS

from ftcontrol.errors import DimensionError, InputError
from ftcontrol.planning.oracle import build_reach_problem, lock_survives, survival_map
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation

sys.path.insert(0, str(ROOT / "tests" / "sim"))
from test_ft_limits import LIM, branches  # noqa: E402  (the closed-form planar 3R oracle)


@pytest.fixture(scope="module")
def planar() -> tuple:
    # a 1.8 m line from the campaign's start inwards and down: many locks live, many die
    sc = load_scenario(SCENARIOS / "campaign_planar3r.toml").with_overrides(
        initial={"mode": "q", "q": [0.0, 1.5, -1.0]}, path={"type": "line", "duration": 3.0, "offset": [-0.8, -1.6, 0.0]})
    sim = build_simulation(sc, strategy="min-norm")
    problem = build_reach_problem(sim.kinematics, sim.path, samples=32)
    return sim, problem


MARGIN = 1e-3  # the oracle keeps 1 mrad inside the real range: so does the closed form here


def closed_form(i: int, theta: float, p: np.ndarray) -> dict[int, np.ndarray]:
    """The closed-form branches of a lock of joint ``i`` at ``theta`` reaching ``p``, within
    the real range less 1 mrad."""
    return {s: q for s, q in branches(i, theta, p).items() if np.all(np.abs(q) <= LIM - MARGIN)}


def closed_form_viable(i: int, theta: float, points: np.ndarray, k: int, max_jump: float) -> dict[int, bool]:
    """Per closed-form branch at point ``k``: it exists at every later point with no jump."""
    sols = [closed_form(i, theta, p) for p in points]
    out = {}
    for s, q in sols[k].items():
        ok, cur = True, q
        for j in range(k + 1, len(points)):
            nxt = sols[j].get(s)
            if nxt is None or float(np.max(np.abs(nxt - cur))) > max_jump:
                ok = False
                break
            cur = nxt
        out[s] = ok
    return out


def test_oracle_matches_the_closed_form_planar3r(planar: tuple) -> None:
    """Every branch of every lock on a grid (3 joints x 25 angles x 9 instants): the oracle's
    verdict from that configuration is the closed form's."""
    _, pr = planar
    points = pr.positions[:, :2]
    checked, agree, both = 0, 0, {True: 0, False: 0}
    for i in range(3):
        for theta in np.linspace(-2.8, 2.8, 25):
            for k in range(0, pr.samples, 4):
                for s, truth in closed_form_viable(i, float(theta), points, k, pr.max_jump).items():
                    q = closed_form(i, float(theta), points[k])[s]
                    v = lock_survives(pr, q, i, k)
                    checked += 1
                    agree += v.survives == truth
                    both[truth] += 1
    assert both[True] > 100 and both[False] > 100  # the grid holds both kinds of locks
    assert agree == checked, f"{checked - agree} of {checked} verdicts differ from the closed form"


def test_survival_map_is_the_batch_of_lock_survives(planar: tuple) -> None:
    sim, pr = planar
    ik_motion = np.array([closed_form(0, 0.3, p)[1] if 1 in closed_form(0, 0.3, p) else np.full(3, np.nan)
                          for p in pr.positions[:, :2]])
    assert np.all(np.isfinite(ik_motion[:9]))
    motion = np.vstack([ik_motion[:9], np.repeat(ik_motion[8:9], pr.samples - 9, axis=0)])
    m = survival_map(pr, motion, joints=[0, 2], instants=[0, 4, 8])
    assert m.survives.shape == (2, 3) and m.times.tolist() == pr.times[[0, 4, 8]].tolist()
    for a, j in enumerate([0, 2]):
        for b, k in enumerate([0, 4, 8]):
            v = lock_survives(pr, motion[k], j, k)
            assert (m.survives[a, b], m.first_failing[a, b], m.reasons[a][b]) == (v.survives, v.first_failing, v.reason)
            assert v.survives == (v.first_failing == -1) == (v.reason == "")
            if v.survives:  # the witness follows the path: every sample reached within tolerance
                assert v.path.shape == (pr.samples - k, 3) and np.all(np.abs(v.path[:, j] - motion[k, j]) < 1e-12)
                for s, q in zip(range(k, pr.samples), v.path):
                    p, _ = sim.kinematics.forward(q)
                    assert np.linalg.norm(p[:2] - pr.positions[s, :2]) < 1e-5


def test_oracle_rejects_bad_input(planar: tuple) -> None:
    _, pr = planar
    with pytest.raises(DimensionError):
        lock_survives(pr, [0.0, 1.0], 0, 0)
    with pytest.raises(InputError):
        lock_survives(pr, [0.0, 1.5, -1.0], 3, 0)
    with pytest.raises(InputError):
        lock_survives(pr, [0.0, 1.5, -1.0], 0, pr.samples)
    with pytest.raises(DimensionError):
        survival_map(pr, np.zeros((3, 3)))


def test_oracle_verdicts_match_dense_simulation_of_the_locked_planar3r() -> None:
    """3 joints x 3 failure times on a 2 s line: the arm runs under min-norm, the joint locks
    in MuJoCo at the sample time, and ``task_recovered`` (the simulated reduced arm followed
    the rest of the path within 5 mm) is the oracle's verdict from the configuration the
    arm had there (read off the run without the failure: the runs agree until the lock)."""
    from ftcontrol.experiments.runner import run_scenario

    sc = load_scenario(SCENARIOS / "campaign_planar3r.toml").with_overrides(
        initial={"mode": "q", "q": [0.0, 1.5, -1.0]}, path={"type": "line", "duration": 2.0, "offset": [-1.2, 0.6, 0.0]})
    sim = build_simulation(sc, strategy="min-norm")
    rec = sim.run()
    n = rec.size
    pr = build_reach_problem(sim.kinematics, sim.path, samples=16, speed=sim.controller.velocity_limits)
    outcomes = []
    for k in (2, 6, 10):
        q = np.array([np.interp(pr.times[k], rec.t[:n], rec.q[:n, j]) for j in range(3)])
        for j in range(3):
            verdict = lock_survives(pr, q, j, k).survives
            failed = sc.with_overrides(failures=[{"joint": f"j{j + 1}", "time": float(pr.times[k])}])
            recovered = run_scenario(failed, strategy="min-norm", out_dir=None, log=False).summary["task_recovered"]
            outcomes.append((j, k, verdict, recovered))
    assert {o[3] for o in outcomes} == {True, False}  # both kinds of cells on the grid
    assert all(v == r for _, _, v, r in outcomes), outcomes
