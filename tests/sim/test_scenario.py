"""Scenario validation: every shipped scenario is valid; every bad input is a one-line
error naming the file and the field, and the CLI exits 2 without writing anything."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from ftcontrol import cli
from ftcontrol.errors import InputError, ScenarioError
from ftcontrol.sim.scenario import load_scenario
from ftcontrol.sim.simulation import build_simulation
from conftest import ROOT

SCENARIOS = ROOT / "scenarios"
SHIPPED = sorted(SCENARIOS.glob("*.toml"))
PLANAR3R = json.dumps(str(ROOT / "models" / "planar3r.xml"))


def template(
    *,
    model: str = f'path = {PLANAR3R}\nsite = "ee"\ntask = "planar-xy"',
    path: str = 'type = "line"\nduration = 2.0\noffset = [-0.3, 0.3, 0.0]',
    controller: str = 'strategy = "relative-maximin"',
    initial: str = "q = [0.0, 1.5, -1.0]",
    failures: str = '[[failures]]\njoint = "j1"\ntime = 1.0',
    top: str = 'name = "bad"',
) -> str:
    return f"{top}\n\n[model]\n{model}\n\n[path]\n{path}\n\n[controller]\n{controller}\n\n[initial]\n{initial}\n\n{failures}\n"


def validate(path: Path) -> None:
    """Everything the CLI checks before it writes: the file and the model-dependent checks."""
    build_simulation(load_scenario(path))


@pytest.mark.parametrize("path", SHIPPED, ids=[p.stem for p in SHIPPED])
def test_shipped_scenarios_validate(path: Path) -> None:
    sc = load_scenario(path)
    if not sc.model_path.is_file():
        pytest.skip(f"model {sc.model_path} is not available")
    sim = build_simulation(sc)
    assert sim.kinematics.n > sim.kinematics.m
    assert sc.end_time > 0
    assert all(f.time < sc.end_time for f in sim.failures)


def test_template_is_valid(tmp_path: Path) -> None:
    f = tmp_path / "good.toml"
    f.write_text(template())
    validate(f)


BAD: dict[str, tuple[dict[str, str], str, list[str]]] = {
    # name: (template overrides, field named in the message, other words the message must hold)
    "missing_model_path": ({"model": 'site = "ee"\ntask = "planar-xy"'}, "[model].path", ["missing"]),
    "unknown_key": ({"controller": 'strategy = "relative-maximin"\nspeed_boost = 2.0'}, "[controller].speed_boost", ["unknown key"]),
    "unknown_top_key": ({"top": 'name = "bad"\ncolour = "red"'}, "colour", ["unknown key"]),
    "unknown_joint": ({"failures": '[[failures]]\njoint = "elbow"\ntime = 1.0'}, "[[failures]] #1.joint", ["'elbow'", "j1, j2, j3"]),
    "unknown_site": ({"model": f'path = {PLANAR3R}\nsite = "tool0"\ntask = "planar-xy"'}, "[model].site", ["'tool0'", "ee"]),
    "failure_after_run": ({"failures": '[[failures]]\njoint = "j1"\ntime = 9.0'}, "[[failures]] #1.time", ["outside the run"]),
    "failure_negative_time": ({"failures": '[[failures]]\njoint = "j1"\ntime = -1.0'}, "[[failures]] #1.time", []),
    "nan_gain": ({"controller": 'strategy = "relative-maximin"\ngain = nan'}, "[controller].gain", []),
    "nan_failure_time": ({"failures": '[[failures]]\njoint = "j1"\ntime = nan'}, "[[failures]] #1.time", []),
    "nan_path_offset": ({"path": 'type = "line"\nduration = 2.0\noffset = [nan, 0.3, 0.0]'}, "[path].offset", ["finite"]),
    "nan_duration": ({"path": 'type = "line"\nduration = nan\noffset = [-0.3, 0.3, 0.0]'}, "[path]", ["duration"]),
    "negative_duration": ({"path": 'type = "line"\nduration = -2.0\noffset = [-0.3, 0.3, 0.0]'}, "[path]", ["duration"]),
    "start_outside_limits": ({"initial": "q = [0.0, 3.5, -1.0]"}, "[initial]", ["j2", "range"]),
    "unreachable_path": ({"path": 'type = "line"\nduration = 2.0\nend = [10.0, 0.0, 0.0]'}, "[path]", ["unreachable", "reach"]),
    "wrong_q_length": ({"initial": "q = [0.0, 1.5]"}, "[initial].q", ["3"]),
    "unknown_strategy": ({"controller": 'strategy = "telepathy"'}, "[controller].strategy", ["'telepathy'", "relative-maximin"]),
    "pairwise_on_planar3r": ({"controller": 'strategy = "pairwise-maximin"'}, "[controller].strategy", ["pairwise-maximin", "redundancy"]),
    "unknown_solver": ({"controller": 'solver = "gurobi"'}, "[controller].solver", ["'gurobi'"]),
    "negative_gain": ({"controller": "gain = -1.0"}, "[controller].gain", []),
    "missing_path_type": ({"path": "duration = 2.0"}, "[path]", ["type"]),
    "unknown_path_type": ({"path": 'type = "spiral"\nduration = 2.0'}, "[path].type", ["'spiral'"]),
    "twice_failing_joint": ({"failures": '[[failures]]\njoint = "j1"\ntime = 1.0\n\n[[failures]]\njoint = "j1"\ntime = 1.5'}, "[[failures]]", ["twice"]),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_is_a_one_line_error(case: str, tmp_path: Path) -> None:
    overrides, field, words = BAD[case]
    f = tmp_path / f"{case}.toml"
    f.write_text(template(**overrides))
    with pytest.raises(InputError) as info:
        validate(f)
    err = info.value
    assert isinstance(err, (ScenarioError, InputError))
    msg = str(err)
    assert "\n" not in msg
    assert str(f) in msg, msg
    assert field in msg, msg
    for w in words:
        assert w in msg, (w, msg)


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_through_cli_exits_2_and_writes_nothing(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    overrides, field, _ = BAD[case]
    f = tmp_path / f"{case}.toml"
    f.write_text(template(**overrides))
    out = tmp_path / "out"
    assert cli.main(["run", str(f), "--out", str(out)]) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1, cap.err
    assert lines[0].startswith("ftcontrol: error: ") and field in lines[0] and str(f) in lines[0]
    assert cap.out == ""
    assert not out.exists() or not any(out.iterdir())


def test_missing_and_malformed_files(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "nope.toml")
    bad = tmp_path / "syntax.toml"
    bad.write_text("[model\npath = 1\n")
    with pytest.raises(ScenarioError) as info:
        load_scenario(bad)
    assert str(bad) in str(info.value)


def test_with_overrides_revalidates() -> None:
    sc = load_scenario(SCENARIOS / "planar3r_line.toml")
    sc2 = sc.with_overrides(failures=[], seed=3)
    assert sc2.failures == [] and sc2.seed == 3 and sc2.model_path == sc.model_path
    assert sc.with_strategy("min-norm").controller.strategy == "min-norm"
    with pytest.raises(Exception):
        sc.with_strategy("telepathy")


# ---------------------------------------------------------------------- schema and allowed keys


def test_schema_command_prints_json_schema_with_every_path_type(capsys: pytest.CaptureFixture[str]) -> None:
    from ftcontrol.sim.path_specs import PATH_TYPES

    assert cli.main(["schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert "source" not in schema["properties"]
    assert set(schema["required"]) == {"model", "path"}
    mapping = schema["properties"]["path"]["discriminator"]["mapping"]
    assert set(mapping) == set(PATH_TYPES)
    for ref in mapping.values():
        sub = schema["$defs"][ref.rsplit("/", 1)[-1]]
        assert sub["additionalProperties"] is False
        assert all("description" in prop for prop in sub["properties"].values())


def test_schema_markdown_command(capsys: pytest.CaptureFixture[str]) -> None:
    from ftcontrol.sim.path_specs import PATH_TYPES
    from ftcontrol.sim.schema_doc import schema_markdown

    assert cli.main(["schema", "--markdown"]) == 0
    text = capsys.readouterr().out
    assert text == schema_markdown()
    for kind in PATH_TYPES:
        assert f'`type = "{kind}"`' in text
    for table in ("[model]", "[controller]", "[initial]", "[[failures]]", "[path].points"):
        assert table in text
    # The documentation's reference is generated from the same function when it is built
    # (docs/conf.py; tests/test_docs.py::test_generated_pages_match_the_code).


def test_every_scenario_field_is_described() -> None:
    from ftcontrol.sim.schema_doc import scenario_json_schema

    schema = scenario_json_schema()
    for name, sub in [("Scenario", schema), *schema["$defs"].items()]:
        for key, prop in sub.get("properties", {}).items():
            assert prop.get("description"), f"{name}.{key} has no description"


ALLOWED_CASES = {
    "hold": ('type = "hold"\nduration = 2.0\nradius = 0.1', "[path].radius", ["type", "duration", "tolerance", "orientation_tolerance", "settle", "recovery_window"]),
    "line": ('type = "line"\nduration = 2.0\noffset = [-0.3, 0.3, 0.0]\nspeed = 2', "[path].speed", ["type", "duration", "tolerance", "orientation_tolerance", "settle", "recovery_window", "end", "offset"]),
    "circle": ('type = "circle"\nduration = 2.0\nradius = 0.1\nnormal = [0, 0, 1]\nsize = 1', "[path].size", ["type", "duration", "tolerance", "orientation_tolerance", "settle", "recovery_window", "normal", "center", "turns", "radius"]),
    "figure-eight": ('type = "figure-eight"\nduration = 2.0\nsize = 0.1\nnormal = [0, 0, 1]\nradius = 1', "[path].radius", ["type", "duration", "tolerance", "orientation_tolerance", "settle", "recovery_window", "normal", "center", "turns", "size"]),
    "waypoints": ('type = "waypoints"\nduration = 2.0\npoints = [{ time = 1.0, position = [0, 0, 0] }]\nend = [0, 0, 0]', "[path].end", ["type", "duration", "tolerance", "orientation_tolerance", "settle", "recovery_window", "points"]),
    "waypoint": ('type = "waypoints"\nduration = 2.0\npoints = [{ time = 1.0, position = [0, 0, 0], speed = 1 }]', "[path].points[0].speed", ["time", "position", "quat", "rpy"]),
}


@pytest.mark.parametrize("case", sorted(ALLOWED_CASES))
def test_unknown_path_key_lists_exactly_the_allowed_keys(case: str, tmp_path: Path) -> None:
    path, field, allowed = ALLOWED_CASES[case]
    f = tmp_path / "bad.toml"
    f.write_text(template(path=path))
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{f}: {field}: unknown key; allowed: "), msg
    assert msg.split("allowed: ", 1)[1].split(", ") == allowed


def test_unknown_top_level_and_section_keys_list_allowed_keys(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    f.write_text(template(top='name = "bad"\ncolour = "red"'))
    with pytest.raises(ScenarioError, match=r"colour: unknown key; allowed: name, description, seed, model, path, controller, initial, failures, limits, obstacles, model_error$"):
        load_scenario(f)
    f.write_text(template(initial="q = [0.0, 1.5, -1.0]\nspeed = 1"))
    with pytest.raises(ScenarioError, match=r"\[initial\]\.speed: unknown key; allowed: mode, q, key, optimize_from, optimize_time, optimize_search, optimize_starts, noise$"):
        load_scenario(f)


def test_path_errors_at_load_name_the_field(tmp_path: Path) -> None:
    f = tmp_path / "bad.toml"
    cases = {
        'type = "circle"\nduration = 2.0\nradius = -1\nnormal = [0, 0, 1]': "[path].radius: must be > 0, got -1",
        'type = "circle"\nduration = 2.0\nradius = 0.1\nnormal = [0, 0, 0]': "[path].normal: must be nonzero",
        'type = "line"\nduration = 2.0\noffset = [0, 0]': "[path].offset: must be a list of 3 numbers, got 2 items",
        'type = "waypoints"\npoints = [{ time = 1.0, position = [0, 0, 0] }]': "[path].duration: missing required key",
        "duration = 2.0": "[path].type: missing required key; one of hold, line, circle, figure-eight, waypoints",
    }
    for path, expected in cases.items():
        f.write_text(template(path=path))
        with pytest.raises(ScenarioError) as info:
            load_scenario(f)
        assert str(info.value).startswith(f"{f}: {expected}"), str(info.value)
