"""The typed results schema (ftcontrol.io.summary_schema): it produces summary.json, reads
it back with one-line errors, and every key the tables, results.csv and the report use
exists in it (checked by reading those modules' source, not by restating their keys)."""

from __future__ import annotations

import ast
import inspect
import json
import textwrap
from pathlib import Path

import pytest
from conftest import SCENARIOS

from ftcontrol.errors import InputError
from ftcontrol.experiments.compare_plots import TABLE
from ftcontrol.experiments.runner import run_scenario
from ftcontrol.io.atomic import json_text
from ftcontrol.io.summary_schema import (
    RESULT_COLUMNS,
    FailureRecord,
    Summary,
    TrackingStats,
    field_info,
    flatten,
    read_summary,
    summary_json_schema,
    summary_markdown,
)
from ftcontrol.sim.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]

# The key order of format ftcontrol.summary/1 as written before the schema existed (the
# file format's compatibility, not the code's output).
V1_KEYS = ["format", "scenario", "strategy", "seed", "model", "site", "task", "joints", "scale", "failures", "tracking",
           "task_completed", "tolerance", "orientation_tolerance", "min_r_pre_failure", "min_r_at_failure",
           "failed_joint_r_at_failure", "failed_joint_w_at_failure", "final_min_r", "final_w", "locked_drift_max",
           "slack_solves", "joint_limit_steps", "control_steps", "sim_time", "wall_time", "realtime_factor", "complete",
           "lock_transient", "task_recovered", "recovery_window", "start_measure", "max_joint_speed", "status",
           "events", "warnings"]
V1_FAILURE_KEYS = ["joint", "time", "detected_time", "mode", "failure_angle", "locked_angle", "guaranteed",
                   "r_at_failure", "w_at_failure"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run")
    run_scenario(load_scenario(SCENARIOS / "planar3r_line.toml"), out_dir=out, log=False)
    return out


def test_real_summary_round_trips_byte_for_byte(run_dir: Path) -> None:
    text = (run_dir / "summary.json").read_text(encoding="utf-8")
    s = read_summary(run_dir / "summary.json")
    assert isinstance(s, Summary) and s.status == "complete" and s.failures
    assert json_text(s.dump()) == text  # the model reproduces the file exactly: same keys, order, values
    data = json.loads(text)
    assert list(data) == V1_KEYS and list(data["failures"][0]) == V1_FAILURE_KEYS
    assert "error" not in data


def test_flatten_reads_the_schema_paths(run_dir: Path) -> None:
    data = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    row = flatten(data)
    assert list(row) == [c.name for c in RESULT_COLUMNS]
    assert row["post_max_position"] == data["tracking"]["post_failure"]["max_position"]
    assert row["post_recovery_rms_position"] == data["tracking"]["post_recovery"]["rms_position"]
    assert row["lock_peak_position"] == data["lock_transient"]["peak_position"]
    assert row["locked_angle"] == data["failures"][0]["locked_angle"]
    assert row["guaranteed"] is None  # no certificate: min-norm-like strategy
    assert flatten({})["task_completed"] is None  # a partial summary (a cell that raised) flattens too


def test_results_csv_header_is_unchanged() -> None:
    """Deriving the columns from the schema kept results.csv's header (old campaigns resume)."""
    from ftcontrol.experiments.campaign.store import FILE_COLUMNS

    old = ("cell_id,strategy,failed_joints,failure_time,seed,task,start,task_params,mode,detection_delay,"
           "task_completed,guaranteed,failure_angle,locked_angle,pre_rms_position,pre_max_position,"
           "pre_rms_orientation,pre_max_orientation,post_rms_position,post_max_position,post_rms_orientation,"
           "post_max_orientation,task_recovered,post_recovery_rms_position,post_recovery_max_position,"
           "post_recovery_rms_orientation,post_recovery_max_orientation,lock_peak_position,lock_peak_orientation,"
           "recovery_time,start_measure,min_r_pre_failure,min_r_at_failure,failed_joint_r_at_failure,"
           "failed_joint_w_at_failure,final_min_r,final_w,locked_drift_max,slack_solves,joint_limit_steps,"
           "control_steps,tolerance,orientation_tolerance,scale,sim_time,wall_time,realtime_factor,complete,error,"
           "checksum")
    assert ",".join(FILE_COLUMNS) == old


@pytest.mark.parametrize("edit, field", [
    (lambda d: d.pop("format"), "format"),
    (lambda d: d.update(format="ftcontrol.summary/0"), "format"),
    (lambda d: d.pop("task_recovered"), "task_recovered"),
    (lambda d: d.update(surprise=1), "surprise"),
    (lambda d: d["failures"][0].update(time="soon"), "failures[0].time"),
    (lambda d: d["tracking"]["pre_failure"].pop("max_position"), "tracking.pre_failure.max_position"),
    (lambda d: d.update(status="paused"), "status"),
])
def test_old_or_foreign_summary_is_a_one_line_error(run_dir: Path, tmp_path: Path, edit, field) -> None:  # type: ignore[no-untyped-def]
    data = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    edit(data)
    path = tmp_path / "summary.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(InputError) as exc:
        read_summary(path)
    msg = str(exc.value)
    assert "\n" not in msg and str(path) in msg and field in msg, msg


def test_unreadable_summary_is_a_one_line_error(tmp_path: Path) -> None:
    for content in ("{not json", "[1, 2]"):
        (tmp_path / "summary.json").write_text(content, encoding="utf-8")
        with pytest.raises(InputError, match="summary.json"):
            read_summary(tmp_path / "summary.json")
    with pytest.raises(InputError, match="cannot read"):
        read_summary(tmp_path / "absent.json")


def test_every_table_column_is_a_schema_path() -> None:
    for c in TABLE:
        for p in c.paths:
            field_info(p)  # KeyError if not in the schema
    for c in RESULT_COLUMNS:
        field_info(c.path)
    with pytest.raises(KeyError):
        field_info("tracking.pre_failure.median_position")


def _row_keys(source: object, names: set[str]) -> set[str]:
    """The constant key paths the source of ``source`` (a module or function) reads from
    variables called ``names``: ``s["a"]["b"]`` and ``s["a"].get("b")`` give ``a`` and
    ``a.b``; a non-constant index (``ra[k]["x"]``, ``s["failures"][0]``) is skipped over."""
    keys: set[str] = set()

    def chain(node: ast.AST) -> tuple[str | None, list[str]]:
        parts: list[str] = []
        while isinstance(node, ast.Subscript):
            if isinstance(node.slice, ast.Constant) and isinstance(node.slice.value, str):
                parts.insert(0, node.slice.value)
            node = node.value
        return (node.id if isinstance(node, ast.Name) else None), parts

    for node in ast.walk(ast.parse(textwrap.dedent(inspect.getsource(source)))):  # type: ignore[arg-type]
        if isinstance(node, ast.Subscript):
            name, parts = chain(node)
        elif (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "get"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            name, parts = chain(node.func.value)
            parts = [*parts, node.args[0].value]
        else:
            continue
        if name in names and parts:
            keys.add(".".join(parts))
    return keys


def test_every_results_key_the_campaign_reads_is_a_derived_column() -> None:
    """report.py, evaluation.py and heatmaps.py read results.csv rows (variables ``r``, ``ra``,
    ``rb``): every key they read is one of the file's columns, which come from the schema."""
    from ftcontrol.experiments.campaign import evaluation, heatmaps, report
    from ftcontrol.experiments.campaign.store import ALL_COLUMNS

    used = set()
    for m in (report, evaluation, heatmaps):
        used |= _row_keys(m, {"r", "ra", "rb"})
    assert used, "the scan found nothing: the variable names changed"
    assert {"task_completed", "task_recovered", "post_max_position"} <= used
    assert used <= set(ALL_COLUMNS), sorted(used - set(ALL_COLUMNS))


def test_every_summary_key_the_printouts_read_is_in_the_schema() -> None:
    """``ftcontrol run``'s printout (io/analysis.py: ``s`` a summary, ``f`` a failure, ``st`` tracking
    statistics) and the compare plots' legend (``sm``, ``first``): every path is in the schema."""
    from ftcontrol.experiments import compare_plots
    from ftcontrol.io import analysis

    top = (_row_keys(analysis.print_summary, {"s"}) | _row_keys(analysis._recovered, {"s"})
           | _row_keys(compare_plots.write_plots, {"sm", "first"}))
    assert {"task_completed", "failures", "tracking.pre_failure", "tolerance"} <= top
    for path in top:
        field_info(path)  # KeyError if not in the schema
    from ftcontrol.experiments import compare

    top |= _row_keys(compare.compare_strategies, {"first"})
    assert "failures" in top
    for path in top:
        field_info(path)
    failure_keys = _row_keys(analysis.print_summary, {"f"}) | _row_keys(compare.compare_strategies, {"f"})
    assert {"joint", "detected_time"} <= failure_keys <= set(FailureRecord.model_fields)
    assert _row_keys(analysis._tracking, {"st"}) <= set(TrackingStats.model_fields)


def test_json_schema_documents_every_field_with_its_unit() -> None:
    schema = Summary.model_json_schema()
    assert schema == summary_json_schema()
    no_unit = {"seed", "start_measure"}  # an index; the strategy's own measure (its unit depends on it)
    for name, sub in [("Summary", schema), *schema["$defs"].items()]:
        for key, prop in sub["properties"].items():
            assert prop.get("description"), f"{name}.{key} has no description"
            types = {prop.get("type")} | {p.get("type") for p in prop.get("anyOf", [])}
            if types & {"number", "integer"} and key not in no_unit:
                assert prop.get("unit"), f"{name}.{key} is a number without a unit"


def test_docs_summary_format_is_generated_and_up_to_date() -> None:
    text = (ROOT / "docs" / "summary_format.md").read_text(encoding="utf-8")
    assert text == summary_markdown(), "stale: run `python -m ftcontrol.io.summary_schema > docs/summary_format.md`"
    for key in Summary.model_fields:
        assert f"| `{key}` |" in text
    for c in RESULT_COLUMNS:
        assert f"| `{c.name}` | `{c.path}` |" in text
