"""Files in and out: run summaries, Rerun recordings (writing, the blueprint, reading back),
DH tables and the DH -> MJCF builder, and the atomic-write helpers every writer uses.

Imports flow one way: ``ftcontrol.io`` may use ``core``, ``control``, ``sim`` and
``errors``, never ``experiments`` or the CLI.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from ftcontrol._lazy import lazy_attributes

if TYPE_CHECKING:
    from ftcontrol.io.atomic import atomic_path, atomic_write_bytes, atomic_write_json, atomic_write_text
    from ftcontrol.io.dh_mjcf import dh_to_mjcf, write_dh_model
    from ftcontrol.io.dh_table import DHRow, DHTable, dh_forward, dh_transform, read_dh_table
    from ftcontrol.io.summary import SUMMARY_FORMAT, csv_value, summarize, tracking_stats
    from ftcontrol.io.summary_schema import Summary, read_summary
    from ftcontrol.io.recording_schema import APPLICATION_ID, ENTITY_PATHS, INCOMPLETE_MESSAGE, TIMELINE
    from ftcontrol.io.recording import RecordingMeta, RecordingWriteError, RunRecording, open_recording, write_recording
    from ftcontrol.io.rerun_live import spawn_viewer
    from ftcontrol.io.blueprint import make_blueprint
    from ftcontrol.io.rerun_read import TextLogEntry, read_series, read_text_log, read_text_log_entries

# imported on first use (ftcontrol._lazy): the Rerun modules import the Rerun SDK, the DH
# builder MuJoCo, the summaries the simulation
_LAZY: dict[str, str] = {
    "atomic_path": "ftcontrol.io.atomic",
    "atomic_write_bytes": "ftcontrol.io.atomic",
    "atomic_write_json": "ftcontrol.io.atomic",
    "atomic_write_text": "ftcontrol.io.atomic",
    "dh_to_mjcf": "ftcontrol.io.dh_mjcf",
    "write_dh_model": "ftcontrol.io.dh_mjcf",
    "DHRow": "ftcontrol.io.dh_table",
    "DHTable": "ftcontrol.io.dh_table",
    "dh_forward": "ftcontrol.io.dh_table",
    "dh_transform": "ftcontrol.io.dh_table",
    "read_dh_table": "ftcontrol.io.dh_table",
    "SUMMARY_FORMAT": "ftcontrol.io.summary",
    "csv_value": "ftcontrol.io.summary",
    "summarize": "ftcontrol.io.summary",
    "tracking_stats": "ftcontrol.io.summary",
    "Summary": "ftcontrol.io.summary_schema",
    "read_summary": "ftcontrol.io.summary_schema",
    "APPLICATION_ID": "ftcontrol.io.recording_schema",
    "ENTITY_PATHS": "ftcontrol.io.recording_schema",
    "INCOMPLETE_MESSAGE": "ftcontrol.io.recording_schema",
    "TIMELINE": "ftcontrol.io.recording_schema",
    "RecordingMeta": "ftcontrol.io.recording",
    "RecordingWriteError": "ftcontrol.io.recording",
    "RunRecording": "ftcontrol.io.recording",
    "open_recording": "ftcontrol.io.recording",
    "write_recording": "ftcontrol.io.recording",
    "spawn_viewer": "ftcontrol.io.rerun_live",
    "make_blueprint": "ftcontrol.io.blueprint",
    "TextLogEntry": "ftcontrol.io.rerun_read",
    "read_series": "ftcontrol.io.rerun_read",
    "read_text_log": "ftcontrol.io.rerun_read",
    "read_text_log_entries": "ftcontrol.io.rerun_read",
}

__getattr__, __dir__ = lazy_attributes(__name__, _LAZY)

__all__ = [
    "APPLICATION_ID",
    "ENTITY_PATHS",
    "INCOMPLETE_MESSAGE",
    "SUMMARY_FORMAT",
    "TIMELINE",
    "DHRow",
    "DHTable",
    "RecordingMeta",
    "RecordingWriteError",
    "RunRecording",
    "Summary",
    "TextLogEntry",
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_json",
    "atomic_write_text",
    "csv_value",
    "dh_forward",
    "dh_to_mjcf",
    "dh_transform",
    "make_blueprint",
    "open_recording",
    "read_dh_table",
    "read_series",
    "read_summary",
    "read_text_log",
    "read_text_log_entries",
    "spawn_viewer",
    "summarize",
    "tracking_stats",
    "write_dh_model",
    "write_recording",
]
