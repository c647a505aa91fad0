"""Artificial joint limits (ftcontrol.sim.ft_limits) checked against an independent oracle:
the closed-form inverse kinematics of the equal-link planar 3R after a lock.

With unit links and joint ``i`` locked at ``theta`` the planar 3R is a 2R arm (links ``L1``,
``L2``, a constant angle offset ``phi``):

* j1 locked: base at ``e^{i theta}``, ``L1 = L2 = 1``;
* j2 locked: ``L1 = |1 + e^{i theta}| = 2 |cos(theta/2)|``, ``L2 = 1``, offset ``theta/2``;
* j3 locked: ``L1 = 1``, ``L2 = 2 |cos(theta/2)|``, offset ``theta/2``;

its two branches (the sign of the 2R elbow) are solved by the law of cosines. A branch is
viable from a path point when it exists at every later point (reach and real limits) with
no jump. The oracle checks the certificate on a grid five times finer in angle and with
every one of 97 path samples a failure point -- none of which the search saw.

Bader and Maciejewski (2020) give the exact optimal artificial limits of this arm for their
problem (the largest failure-tolerant *workspace area*); we could not obtain their numbers
here, and our certificate is for a *path*, so this oracle is our own derivation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import SCENARIOS

from ftcontrol.sim.ft_limits import FTCertificate, certify_limits
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation

LIM = 2.9670597  # the model's real range, +-170 degrees
Q0 = [0.0, 2.0, -2.0]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def branches(i: int, theta: float, p: np.ndarray) -> dict[int, np.ndarray]:
    """Closed-form reduced-arm solutions ``{sign: (q1, q2, q3)}`` within the real limits."""
    c = 2 * math.cos(theta / 2)
    if i == 0:
        base, L1, L2 = np.array([math.cos(theta), math.sin(theta)]), 1.0, 1.0
    else:
        base, L1, L2 = np.zeros(2), (abs(c) if i == 1 else 1.0), (1.0 if i == 1 else abs(c))
    v = p - base
    d2 = float(v @ v)
    cb = (d2 - L1 * L1 - L2 * L2) / (2 * L1 * L2) if L1 * L2 > 1e-12 else 2.0
    out: dict[int, np.ndarray] = {}
    if abs(cb) > 1.0:
        return out
    for sign in (1, -1):
        beta = sign * math.acos(cb)
        alpha = math.atan2(v[1], v[0]) - math.atan2(L2 * math.sin(beta), L1 + L2 * math.cos(beta))
        # unit-link chain angles of the 2R, then back to the 3R's joints
        if i == 0:
            q = (theta, _wrap(alpha - theta), _wrap(beta))
        elif i == 1:  # link1+link2 is L1 at angle q1 + theta/2 (c > 0 inside the limits)
            q1 = _wrap(alpha - theta / 2)
            q = (q1, theta, _wrap(beta - theta / 2))
        else:  # link2+link3 is L2 at angle q1 + q2 + theta/2
            q = (_wrap(alpha), _wrap(beta - theta / 2), theta)
        if all(abs(x) <= LIM for x in q):
            out[sign] = np.array(q)
    return out


def oracle_violations(cert: FTCertificate, points: np.ndarray, factor: int = 5) -> list[tuple[int, float, int, str]]:
    """Cells (joint, angle, point index, why) where the certificate's promise fails."""
    bad = []
    ranges = np.array(cert.ranges)
    for i in range(3):
        if not cert.covered[i]:
            continue
        a, b = ranges[i]
        for theta in np.linspace(a, b, int(round((b - a) / cert.resolution)) * factor + 1):
            sols = [branches(i, float(theta), p) for p in points]
            tails = _viable_tails(sols)
            for k in range(len(points)):
                viable = {s: tails[k][s] for s in sols[k]}
                if not any(viable.values()):
                    bad.append((i, float(theta), k, "no viable branch"))
                    continue
                for s, ok in viable.items():
                    others = np.delete(sols[k][s], i)
                    box = np.delete(ranges, i, axis=0)
                    if not ok and np.all(others >= box[:, 0] - 1e-6) and np.all(others <= box[:, 1] + 1e-6):
                        bad.append((i, float(theta), k, f"dead branch {s} inside the box"))
    return bad


def _viable_tails(sols: list[dict[int, np.ndarray]]) -> list[dict[int, bool]]:
    """Backward pass: branch ``s`` is viable at point ``k`` when it exists there and at
    ``k + 1`` without a jump, and is viable at ``k + 1`` (the last point: when it exists)."""
    out: list[dict[int, bool]] = [{} for _ in sols]
    out[-1] = {s: True for s in sols[-1]}
    for k in range(len(sols) - 2, -1, -1):
        for s, q in sols[k].items():
            nxt = sols[k + 1].get(s)
            out[k][s] = nxt is not None and float(np.max(np.abs(nxt - q))) <= 0.35 and out[k + 1][s]
    return out


@pytest.fixture(scope="module")
def planar() -> tuple:
    sc = load_scenario(SCENARIOS / "campaign_planar3r.toml").with_overrides(initial={"mode": "q", "q": Q0})
    sim = build_simulation(sc)
    cert = certify_limits(sim.kinematics, sim.path, sim.q0, resolution=0.1, failure_points=8, trace_points=32, seeds=3)
    points = np.array([sim.path.sample(t).position[:2] for t in np.linspace(0, sim.path.duration, 97)])
    return sim, cert, points


def test_oracle_branches_reproduce_forward_kinematics() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(-2.5, 2.5, 3)
        p = np.array([math.cos(q[0]) + math.cos(q[0] + q[1]) + math.cos(q.sum()), math.sin(q[0]) + math.sin(q[0] + q[1]) + math.sin(q.sum())])
        for i in range(3):
            sols = branches(i, float(q[i]), p)
            assert any(np.allclose(s, q, atol=1e-7) for s in sols.values())


def test_planar3r_certificate_is_sound_against_the_closed_form_oracle(planar: tuple) -> None:
    sim, cert, points = planar
    assert cert.covered == (True, True, True)
    ranges = np.array(cert.ranges)
    sweep = np.array(cert.nominal_sweep)
    assert np.all(ranges[:, 0] <= sweep[:, 0]) and np.all(ranges[:, 1] >= sweep[:, 1])
    assert oracle_violations(cert, points) == []


def test_planar3r_ranges_are_maximal_within_two_grid_steps(planar: tuple) -> None:
    """Widening any side that is not at the real limit by two grid steps breaks the
    promise in the oracle: the search does not stop early."""
    sim, cert, points = planar
    for j in range(3):
        for side, step in ((0, -2), (1, 2)):
            r = np.array(cert.ranges)
            r[j, side] += step * cert.resolution
            if abs(r[j, side]) >= LIM:
                continue
            wider = FTCertificate(**{**cert.__dict__, "ranges": tuple(map(tuple, r))})
            assert oracle_violations(wider, points, factor=2), (j, side)


def test_start_near_the_workspace_boundary_leaves_j2_uncovered() -> None:
    """From the campaign's start q = (0, 1.5, -1) the tip is 2.44 m from the base; a lock of
    j2 a little beyond 1.5 rad shortens the reach 2 |cos(q2/2)| + 1 below that, so no range
    around the nominal motion is certified for j2 (closed form: 2 cos(0.8) + 1 = 2.39)."""
    sc = load_scenario(SCENARIOS / "campaign_planar3r.toml")
    sim = build_simulation(sc)
    cert = certify_limits(sim.kinematics, sim.path, sim.q0, resolution=0.1, failure_points=4, trace_points=16, seeds=2)
    assert not cert.covered[1] and "j2" in cert.reasons[1]
    assert 2 * math.cos(0.8) + 1 < np.linalg.norm(sim.path.sample(0.0).position[:2])


def test_certificate_is_reproducible_and_serialisable(planar: tuple) -> None:
    sim, cert, _ = planar
    d = cert.to_dict()
    assert d["resolution"] == 0.1 and d["failure_points"] == 8 and len(d["ranges"]) == 3
    assert cert.contains(0, float(np.mean(cert.ranges[0]))) and not cert.contains(0, cert.ranges[0][1] + 0.1)


# ---------------------------------------------------------------------------- the campaigns' settings
@pytest.fixture(scope="module")
def campaign_certs() -> dict[str, tuple]:
    """FT_SEARCH (what ``strategy = "ft-limits"`` uses) on the two planar campaign scenarios."""
    from ftcontrol.sim.ft_limits import FT_SEARCH

    out = {}
    for name in ("campaign_planar3r_ft.toml", "campaign_planar3r.toml"):
        sim = build_simulation(load_scenario(SCENARIOS / name))
        cert = certify_limits(sim.kinematics, sim.path, sim.q0, **FT_SEARCH)
        points = np.array([sim.path.sample(t).position[:2] for t in np.linspace(0, sim.path.duration, 97)])
        out[name] = (cert, points)
    return out


def test_campaign_certificate_is_sound_against_the_closed_form_oracle(campaign_certs: dict[str, tuple]) -> None:
    """The campaigns' certificate (window 0.6 rad, 4 failure points) keeps its promise on a
    grid 5x finer and at 97 failure points, from both planar campaign starts."""
    cert, points = campaign_certs["campaign_planar3r_ft.toml"]
    assert cert.covered == (True, True, True)
    assert oracle_violations(cert, points) == []
    cert, points = campaign_certs["campaign_planar3r.toml"]
    assert cert.covered == (True, False, True)  # j2: no certificate from q = (0, 1.5, -1)
    assert oracle_violations(cert, points) == []


def _widened(cert: FTCertificate, j: int, side: int, steps: int = 2) -> FTCertificate | None:
    r = np.array(cert.ranges)
    r[j, side] += (-steps if side == 0 else steps) * cert.resolution
    if abs(r[j, side]) >= LIM:
        return None
    return FTCertificate(**{**cert.__dict__, "ranges": tuple(map(tuple, r))})


def test_campaign_certificate_bounds_say_which_sides_are_maximal(campaign_certs: dict[str, tuple]) -> None:
    """``bounds`` tells the truth per side: a "certificate" side breaks the oracle two grid
    steps out (maximal); a "window" side is where the 0.6 rad window ends (from
    campaign_planar3r_ft.toml 4 of the 6 sides, and the oracle finds no violation two steps
    beyond them: the box is not maximal there, and says so)."""
    from ftcontrol.sim.ft_limits import FT_SEARCH

    cert, points = campaign_certs["campaign_planar3r_ft.toml"]
    assert cert.window == FT_SEARCH["window"]
    sides = [(j, s, cert.bounds[j][s]) for j in range(3) for s in (0, 1)]
    assert sum(b == "window" for *_, b in sides) == 4
    sweep = np.array(cert.nominal_sweep)
    for j, s, why in sides:
        wider = _widened(cert, j, s)
        assert wider is not None
        if why == "certificate":
            assert oracle_violations(wider, points, factor=2), (j, s)
        else:
            assert why == "window"
            edge = sweep[j, s] + (-1 if s == 0 else 1) * cert.window
            assert abs(cert.ranges[j][s] - edge) < cert.resolution + 1e-9, (j, s)  # the last grid angle inside
            assert oracle_violations(wider, points, factor=2) == [], (j, s)


def test_guaranteed_is_exact_at_the_certified_range() -> None:
    """A lock is guaranteed inside [a_i, b_i] only: no slack outside the range (the old
    ``contains`` accepted locks up to 0.01 rad outside it)."""
    cert = FTCertificate(("j1", "j2"), ((-0.5, 0.7), (1.0, 2.0)), ((-3.0, 3.0),) * 2, (True, False), ("", "no"),
                         0.1, 4, 16, 2, 0, 0, 0, ((0.0, 0.1),) * 2)
    assert cert.contains(0, -0.5) and cert.contains(0, 0.7) and cert.contains(0, 0.1)
    assert not cert.contains(0, 0.7 + 1e-9) and not cert.contains(0, -0.5 - 1e-9)
    assert not cert.contains(0, 0.705) and not cert.contains(0, -0.509)
    assert not cert.contains(1, 1.5)  # not covered
    assert not cert.contains(0, float("nan"))
