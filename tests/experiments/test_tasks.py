"""Task variants for campaigns: reproducible, inside the joint limits, reachable, and
tracked by the simulation without any failure."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from conftest import SCENARIOS
from ftcontrol.core import ArmKinematics, load_model
from ftcontrol.errors import InputError
from ftcontrol.experiments.campaign.tasks import apply_variant, draw_task_variants
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation


@pytest.mark.parametrize("name", ["campaign_iiwa", "campaign_iiwa_pose", "campaign_panda", "campaign_planar3r"])
def test_variants_are_reproducible_valid_and_tracked(name: str) -> None:
    sc = load_scenario(SCENARIOS / f"{name}.toml")
    a = draw_task_variants(sc, 4, seed=3)
    assert a == draw_task_variants(sc, 4, seed=3)
    assert a != draw_task_variants(sc, 4, seed=4)
    kin = ArmKinematics(load_model(sc.model_path), sc.model.site, sc.model.task)
    for v in a:
        q = np.asarray(v.q)
        assert np.all(q > kin.range[:, 0]) and np.all(q < kin.range[:, 1])
        if "nz" in v.params and 2 not in kin.task.rows:
            assert v.path["normal"] == [0.0, 0.0, 1.0]
        if "dz" in v.params and 2 not in kin.task.rows:
            assert v.path["offset"][2] == 0.0
        sim = build_simulation(apply_variant(sc, v).with_overrides(failures=[]))
        d = mujoco.MjData(kin.model)
        kin.set_q(d, q)
        mujoco.mj_forward(kin.model, d)
        assert np.allclose(d.site_xpos[kin.site_id], [v.params["x0"], v.params["y0"], v.params["z0"]], atol=1e-7)
        rec = sim.run()
        assert float(rec.pos_err[: rec.size].max()) < sc.path.tolerance  # no failure: the task holds


def test_unsupported_path_type_is_a_one_line_error() -> None:
    sc = load_scenario(SCENARIOS / "panda_line_waypoints.toml")
    with pytest.raises(InputError, match="--tasks"):
        draw_task_variants(sc, 2, seed=0)
