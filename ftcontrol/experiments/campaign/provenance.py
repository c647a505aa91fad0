"""What a campaign's results depend on, hashed for ``campaign.json`` and ``--resume``;
the exclusive lock on a campaign folder.

:func:`model_files` lists the MJCF file and every file it pulls in: ``<include file>``
(recursively, relative to the including file) and the asset files (``<mesh file>``,
``<texture file>``, ``<hfield file>``, ``<skin file>``, resolved with the compiler's
``meshdir`` / ``texturedir`` / ``assetdir``). :func:`model_digest` hashes them (SHA-256
of each file, then of the sorted ``path:hash`` list), so editing an included file or a mesh
changes the digest. :class:`FolderLock` holds ``fcntl.flock`` on ``<folder>/.lock``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import IO, Any

from ftcontrol.errors import InputError
from ftcontrol.io.outdir import LOCK_NAME

__all__ = ["LOCK_NAME", "FolderLock", "model_digest", "model_files"]

_ASSET_TAGS = {"mesh": "meshdir", "texture": "texturedir", "hfield": "meshdir", "skin": "meshdir"}


def _includes(path: Path, seen: set[Path], out: list[Path], root_dirs: dict[str, Path]) -> None:
    path = path.resolve()
    if path in seen:
        return
    seen.add(path)
    out.append(path)
    try:
        tree = ET.parse(path)
    except (OSError, ET.ParseError):
        return  # unreadable: its bytes are hashed (or the file's absence noted) by model_digest
    for comp in tree.iter("compiler"):
        for key in ("meshdir", "texturedir", "assetdir"):
            if comp.get(key) is not None:
                root_dirs[key] = (path.parent / comp.get(key, "")).resolve()
    for inc in tree.iter("include"):
        f = inc.get("file")
        if f:
            _includes(path.parent / f, seen, out, root_dirs)
    for tag, dirkey in _ASSET_TAGS.items():
        for el in tree.iter(tag):
            f = el.get("file")
            if f:
                base = root_dirs.get(dirkey) or root_dirs.get("assetdir") or root_dirs["model"]
                p = (base / f).resolve()
                if p not in seen:
                    seen.add(p)
                    out.append(p)


def model_files(model_path: str | Path) -> list[Path]:
    """The MJCF file and every file it includes or loads (resolved, in discovery order)."""
    p = Path(model_path).resolve()
    out: list[Path] = []
    _includes(p, set(), out, {"model": p.parent})
    return out


def model_digest(model_path: str | Path) -> tuple[str, dict[str, str]]:
    """``(digest, {path relative to the model's folder: sha256})`` of :func:`model_files`."""
    root = Path(model_path).resolve().parent
    files: dict[str, str] = {}
    for f in model_files(model_path):
        try:
            h = hashlib.sha256(f.read_bytes()).hexdigest()
        except OSError:
            h = "missing"
        files[os.path.relpath(f, root)] = h
    joined = "\n".join(f"{k}:{v}" for k, v in sorted(files.items()))
    return hashlib.sha256(joined.encode()).hexdigest(), files


class FolderLock:
    """An exclusive, non-blocking ``flock`` on ``folder/.lock`` (released on close or exit).

    Raises:
        InputError: another process holds it (field ``--out``).
    """

    def __init__(self, folder: Path) -> None:
        import fcntl

        self.path = Path(folder) / LOCK_NAME
        self.fh: IO[Any] | None = open(self.path, "a+", encoding="utf-8")
        try:
            fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self.fh.close()
            self.fh = None
            raise InputError(f"{folder} is in use by another campaign (locked); wait for it or use another --out",
                             field="--out") from None
        self.fh.seek(0)
        self.fh.truncate()
        self.fh.write(f"{os.getpid()}\n")
        self.fh.flush()

    def close(self) -> None:
        """Release the lock (the lock file stays: removing it would race with a waiter)."""
        if self.fh is not None:
            with contextlib.suppress(OSError):
                self.fh.close()
            self.fh = None

    def __enter__(self) -> FolderLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
