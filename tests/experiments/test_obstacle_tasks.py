"""Task variants among random obstacles (the research line's setting): reproducible from the
seed, the obstacles redrawn per variant with their types and sizes kept, the start and the
path clear of them by the documented distances (checked with MuJoCo's distance and a
closed-form point distance), and a campaign over them runs."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from conftest import SCENARIOS

from ftcontrol import cli
from ftcontrol.experiments.campaign.tasks import apply_variant, draw_task_variants
from ftcontrol.sim.clearance import Clearance
from ftcontrol.sim.obstacles import BoxObstacle, SphereObstacle, point_distance
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation

SCENARIO = SCENARIOS / "campaign_planar3r_obstacles.toml"


def test_variants_redraw_the_obstacles_reproducibly_and_clear_of_start_and_path() -> None:
    sc = load_scenario(SCENARIO)
    a, b = draw_task_variants(sc, 4, 7), draw_task_variants(sc, 4, 7)
    assert a == b and a != draw_task_variants(sc, 4, 8)
    centres = {tuple(ob["position"]) for v in a for ob in v.obstacles}
    assert len(centres) == 4 * len(sc.obstacles)
    for v in a:
        assert [ob["type"] for ob in v.obstacles] == [ob.type for ob in sc.obstacles]
        assert all(ob["position"][2] == 0.0 for ob in v.obstacles)  # in the arm's plane
        vsc = apply_variant(sc, v)
        assert vsc.obstacles[0].radius == sc.obstacles[0].radius  # type: ignore[union-attr]
        assert Clearance.for_scenario(vsc)(np.array(v.q)) >= 0.02 + 0.02 - 1e-9
        path = build_simulation(vsc).path
        for t in np.linspace(0.0, path.duration, 30):
            p = path.sample(float(t)).position
            assert min(point_distance(ob, p) for ob in vsc.obstacles) >= 0.02 + 0.05 - 1e-3


def test_point_distance_matches_closed_form() -> None:
    ball = SphereObstacle(type="sphere", position=[1.0, 0.0, 0.0], radius=0.5)
    assert point_distance(ball, [3.0, 0.0, 0.0]) == pytest.approx(1.5)
    box = BoxObstacle(type="box", position=[0.0, 0.0, 0.0], size=[1.0, 2.0, 3.0], rpy=[0.0, 0.0, np.pi / 2])
    assert point_distance(box, [0.0, 4.0, 0.0]) == pytest.approx(3.0)  # rotated: its x half-size along y
    assert point_distance(box, [0.0, 0.0, 0.0]) == pytest.approx(-1.0)


def test_obstacle_campaign_runs(tmp_path: Path) -> None:
    out = tmp_path / "c"
    assert cli.main(["campaign", str(SCENARIO), "--tasks", "2", "--times", "2", "--strategies", "min-norm",
                     "--joints", "j1", "--out", str(out)]) == 0
    rows = list(csv.DictReader((out / "results.csv").open()))
    assert len({r["task_params"] for r in rows}) == 2 and all("o1_x" in r["task_params"] for r in rows)
