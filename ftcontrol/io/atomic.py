"""Whole-file writes that never leave a half-written file behind.

Every writer of a complete file (``summary.json``, ``run.rrd``, comparison tables and
plots, campaign report / manifest / heat maps, figures, DH models) goes through
:func:`atomic_path`: the content is written to a temporary file in the destination's
folder, then :func:`os.replace` moves it into place (atomic on POSIX and Windows). On any
failure the temporary file is removed and an existing destination is left untouched.

Appenders (the campaign's ``results.csv``) are not whole-file writes and do not use this.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "atomic_write_bytes", "atomic_write_json", "atomic_write_text", "json_text"]

_FILE_MODE = 0o644


@contextlib.contextmanager
def atomic_path(final_path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``final_path``; on success move it into place.

    The temporary name keeps ``final_path``'s suffix (``.x.png.tmp`` would confuse writers
    that pick the format from the extension, such as matplotlib or Rerun), starts with a
    dot and is unique. The folder is created if needed. If the body raises, the temporary
    file is removed and the exception propagates; ``final_path`` is not touched.
    """
    final = Path(final_path)
    folder = final.parent if str(final.parent) else Path(".")
    folder.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(dir=folder, prefix=f".{final.name}.", suffix=f".tmp{final.suffix}")
    os.close(fd)
    tmp = Path(name)
    try:
        os.chmod(tmp, _FILE_MODE)
        yield tmp
        os.replace(tmp, final)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns ``path`` as a :class:`Path`."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def atomic_write_text(path: str | Path, text: str, *, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (no newline translation); returns the path."""
    return atomic_write_bytes(path, text.encode(encoding))


def json_text(obj: Any) -> str:
    """``obj`` as the JSON text of :func:`atomic_write_json` (indent 2, NaN refused, trailing newline)."""
    return json.dumps(obj, indent=2, allow_nan=False) + "\n"


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as JSON (indent 2, NaN refused, trailing newline) atomically."""
    return atomic_write_text(path, json_text(obj))
