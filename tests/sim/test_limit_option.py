"""``--limit`` on ``ftcontrol run``, ``compare`` and ``campaign``: the text form of a
``[[limits]]`` entry, validated by the same model and built by the same registry, with the
same one-line errors (naming the option as written and the field, exit status 2, nothing
written), and a cap given on the command line holds in the physics like one in a file.
(Before: no such option; a list-valued ``max`` in a file was a TypeError traceback.)"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from conftest import SCENARIOS, run_cli
from ftcontrol.errors import InputError
from ftcontrol.experiments.campaign import resolve_campaign
from ftcontrol.experiments.campaign.cells import cell_scenario
from ftcontrol.sim.limit_option import parse_limit_option, with_limit_options
from ftcontrol.sim.scenario import load_scenario, scenario_from_dict


def test_the_text_is_the_file_entry() -> None:
    """``joints`` a list (one name too), numbers numbers, ``;`` a list: what ``[[limits]]``
    with the same keys validates to."""
    entry = parse_limit_option("type=joint-velocity, joints=j1;j3, max=0.05;0.1")
    assert entry.declaration() == {"type": "joint-velocity", "joints": ["j1", "j3"], "max": [0.05, 0.1]}
    assert parse_limit_option("type=joint-velocity,joints=j2,max=1").declaration() == {
        "type": "joint-velocity", "joints": ["j2"], "max": 1.0}
    box = parse_limit_option("type=joint-box,joints=j2,lower=-1,upper=1")
    assert box.declaration() == {"type": "joint-box", "joints": ["j2"], "lower": -1.0, "upper": 1.0}
    sc = load_scenario(SCENARIOS / "planar3r_hold.toml")
    both = with_limit_options(sc, ["type=joint-velocity,max=0.05"])
    assert [d.declaration() for d in both.limits] == [{"type": "joint-velocity", "max": 0.05}]
    assert with_limit_options(sc, None) is sc


@pytest.mark.parametrize(("spec", "field", "says"), [
    ("type=joint-velocity,max=-1", "max", "must be a speed > 0"),
    ("type=joint-velocity,joints=j1;j3,max=0.05;-0.1", "max", "must be a speed > 0"),
    ("type=joint-velocity,max=abc", "max", "must be a speed > 0"),
    ("type=joint-velocity,max=nan", "max", "got nan"),
    ("type=joint-velocty,max=0.05", "type", "unknown limit type 'joint-velocty'; valid: joint-velocity"),
    ("type=joint-velocity,joints=j1;j9,max=0.05", "joints", "unknown joint 'j9'; valid joints: j1, j2, j3"),
    ("type=joint-velocity,joints=j1;j3,max=0.05;0.1;0.2", "max", "2 numbers (one per joint listed)"),
    ("type=joint-velocity", "max", "missing"),
    ("type=joint-velocity,max=0.05,foo=1", "foo", "unknown key for a joint-velocity limit"),
    ("type=joint-velocity,max=0.05,max=0.1", "max", "given twice"),
    ("type=floor", "type", "no geom named 'floor'"),
])
def test_a_bad_limit_is_a_one_line_error(capsys: pytest.CaptureFixture[str], tmp_path: Path, spec: str, field: str,
                                         says: str) -> None:
    out = tmp_path / "out"
    code, stdout, err = run_cli(capsys, "run", "planar3r_hold", "--no-log", "--out", str(out), "--limit", spec)
    assert code == 2 and stdout == ""
    assert err.startswith(f"ftcontrol: error: --limit {spec}: {field}: ") and says in err, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_not_key_value_is_a_one_line_error(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, _, err = run_cli(capsys, "campaign", "campaign_planar3r", "--out", str(tmp_path / "c"), "--limit", "max")
    assert code == 2 and err == "ftcontrol: error: --limit max: 'max' is not key=value (e.g. 'type=joint-velocity,max=0.05')\n"
    assert not (tmp_path / "c").exists()


def test_a_list_cap_in_a_file_is_checked_per_value(tmp_path: Path) -> None:
    """The same model validates the file's entries: a list ``max`` with a negative value is
    the same one-line error (it was a TypeError from pydantic's ``gt`` on a list)."""
    data = {"model": {"path": str(SCENARIOS.parent / "models" / "planar3r.xml"), "task": "planar-xy"},
            "path": {"type": "hold", "duration": 1.0}, "limits": [{"type": "joint-velocity", "max": [0.05, -0.1, 0.2]}]}
    with pytest.raises(InputError, match=r"^x.toml: \[\[limits\]\] #1.max: must be a speed > 0 \(rad/s\)"):
        scenario_from_dict(data, "x.toml", strict=True)


def test_a_cap_on_the_command_line_holds_in_the_physics(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """Two ``--limit`` options on ``run``: j1 and j3 at 0.05 rad/s, j2 at 0.02 rad/s; the
    physics' speeds (``max_joint_speed``) within them to 1e-4 (the servo's uncompensated joint
    damping; tests/control/test_extensions.py), where the free run self-moves at 0.5 rad/s."""
    code, out, err = run_cli(capsys, "run", "planar3r_hold", "--no-log", "--json", "--out", str(tmp_path / "r"),
                           "--limit", "type=joint-velocity,joints=j1;j3,max=0.05", "--limit", "type=joint-velocity,joints=j2,max=0.02")
    assert code == 0, err
    speeds = json.loads(out)["max_joint_speed"]
    caps = [0.05, 0.02, 0.05]
    assert all(v <= c * (1 + 1e-4) for v, c in zip(speeds, caps)), speeds
    assert speeds[1] >= 0.02 * (1 - 1e-3)  # the j2 cap is what binds


def test_compare_takes_the_limit_for_every_strategy(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    out = tmp_path / "cmp"
    code, _, err = run_cli(capsys, "compare", "planar3r_hold", "--strategies", "relative-maximin,manipulability", "--no-log",
                         "--out", str(out), "--limit", "type=joint-velocity,max=0.05")
    assert code == 0, err
    for s in ("relative-maximin", "manipulability"):
        speeds = json.loads((out / s / "summary.json").read_text())["max_joint_speed"]
        assert max(speeds) <= 0.05 * (1 + 1e-4), (s, speeds)


def test_a_campaign_limit_reaches_every_cell_and_its_manifest() -> None:
    path = SCENARIOS / "campaign_planar3r.toml"
    decl = {"type": "joint-velocity", "max": 0.05}
    plan = resolve_campaign(path, strategies="relative-maximin", times="1", limits=[decl], quiet=True)
    plain = resolve_campaign(path, strategies="relative-maximin", times="1", quiet=True)
    assert plan.arguments["limits"] == [decl] and "limits" not in plain.arguments
    assert [c.cell_id for c in plan.cells] == [c.cell_id for c in plain.cells]  # the ids do not change
    for cell in plan.cells:
        sc, _ = cell_scenario(str(plan.scenario_path), cell)
        assert [d.declaration() for d in sc.limits] == [decl]
    assert not cell_scenario(str(plain.scenario_path), plain.cells[0])[0].limits
