"""Files in and out: run summaries, Rerun recordings (writing, the blueprint, reading back),
DH tables and the DH -> MJCF builder, and the atomic-write helpers every writer uses.

Imports flow one way: ``ftcontrol.io`` may use ``core``, ``control``, ``sim`` and
``errors``, never ``experiments`` or the CLI.
"""

from __future__ import annotations

import importlib
from typing import Any

from ftcontrol.io.atomic import atomic_path, atomic_write_bytes, atomic_write_json, atomic_write_text
from ftcontrol.io.dh_mjcf import dh_to_mjcf, write_dh_model
from ftcontrol.io.dh_table import DHRow, DHTable, dh_forward, dh_transform, read_dh_table
from ftcontrol.io.summary import SUMMARY_FORMAT, csv_value, summarize, tracking_stats

# The Rerun modules import the Rerun SDK (slow to import): loaded on first use.
_LAZY: dict[str, str] = {
    "APPLICATION_ID": "ftcontrol.io.rerun_log",
    "ENTITY_PATHS": "ftcontrol.io.rerun_log",
    "spawn_viewer": "ftcontrol.io.rerun_log",
    "write_recording": "ftcontrol.io.rerun_log",
    "TIMELINE": "ftcontrol.io.blueprint",
    "make_blueprint": "ftcontrol.io.blueprint",
    "TextLogEntry": "ftcontrol.io.rerun_read",
    "read_series": "ftcontrol.io.rerun_read",
    "read_text_log": "ftcontrol.io.rerun_read",
    "read_text_log_entries": "ftcontrol.io.rerun_read",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "APPLICATION_ID",
    "ENTITY_PATHS",
    "SUMMARY_FORMAT",
    "TIMELINE",
    "DHRow",
    "DHTable",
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
    "read_dh_table",
    "read_series",
    "read_text_log",
    "read_text_log_entries",
    "spawn_viewer",
    "summarize",
    "tracking_stats",
    "write_dh_model",
    "write_recording",
]
