"""Output folders: fresh default folders, refusal of folders holding results, safe labels.

* :func:`default_out_dir` is ``runs/<label>/<timestamp>`` (a new folder for every run,
  comparison or campaign, so running a command twice never fails and never mixes files),
  with a ``runs/<label>/latest`` symbolic link to the newest one.
* :func:`prepare_out_dir` checks an explicit ``--out`` before any work: it must not be a
  file, lie below a file or be unwritable; a folder that already holds files is refused
  unless ``force``, which clears it first (only a folder that ftcontrol wrote: one with the
  :data:`MARKER` file, or holding only files ftcontrol writes).
* :func:`safe_label` turns a scenario name into one plain file-name component.

Every error is an :class:`~ftcontrol.errors.InputError` naming the option.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import os
import re
import shutil
from pathlib import Path

from ftcontrol.errors import InputError

__all__ = ["LOCK_NAME", "MARKER", "OUTPUT_NAMES", "default_out_dir", "latest_dir", "mark", "prepare_out_dir", "safe_label"]

MARKER = ".ftcontrol-output"
"""Empty file marking a folder written by ftcontrol (``--force`` clears only such folders)."""

OUTPUT_NAMES: frozenset[str] = frozenset({
    MARKER, ".lock", "run.rrd", "run.partial.rrd", "summary.json", "summary.csv", "summary.md", "min_r.png", "w.png",
    "tracking_error.png", "results.csv", "campaign.json", "report.md",
})
"""Names ftcontrol writes into an output folder (besides per-strategy sub-folders)."""

_LABEL_BAD = re.compile(r"[^A-Za-z0-9._+=@-]+")


def safe_label(name: str, *, fallback: str = "scenario") -> str:
    """``name`` as one plain path component: runs of other characters than letters, digits
    and ``._+=@-`` become ``_``, leading dots are dropped, at most 80 characters."""
    s = _LABEL_BAD.sub("_", str(name)).strip("_").lstrip(".")[:80]
    return s or fallback


def _timestamp() -> str:
    return _dt.datetime.now().strftime("%Y%m%d-%H%M%S")


def latest_dir(root: Path, label: str) -> Path:
    """``root/label/latest`` resolved (the newest default folder), or raise InputError."""
    link = Path(root) / label / "latest"
    if not link.exists():
        raise InputError(f"nothing to resume: no {link} (give --out)", field="--out")
    return link.resolve()


def default_out_dir(label: str, root: Path = Path("runs")) -> Path:
    """Create and return a fresh ``root/label/<timestamp>[-k]`` folder; point ``latest`` at it."""
    base = Path(root) / safe_label(label)
    _check_writable(base, "--out")
    base.mkdir(parents=True, exist_ok=True)
    stamp = _timestamp()
    for k in range(1, 10_000):
        out = base / (stamp if k == 1 else f"{stamp}-{k}")
        try:
            out.mkdir()
            break
        except FileExistsError:
            continue
    else:  # pragma: no cover - 10 000 folders in one second
        raise InputError(f"cannot create a fresh folder under {base}", field="--out")
    mark(out)
    _point_latest(base, out.name)
    return out


def _point_latest(base: Path, name: str) -> None:
    link, tmp = base / "latest", base / f".latest.{os.getpid()}"
    with contextlib.suppress(OSError):
        tmp.unlink()
    try:
        os.symlink(name, tmp)
        os.replace(tmp, link)
    except OSError:  # e.g. a file system without symbolic links: no link
        with contextlib.suppress(OSError):
            tmp.unlink()


def mark(folder: Path) -> None:
    """Write the :data:`MARKER` file into ``folder``."""
    with contextlib.suppress(FileExistsError):
        (Path(folder) / MARKER).touch(exist_ok=False)


def _check_writable(path: Path, field: str) -> None:
    """``path`` is not a file, not below a file, and its nearest existing folder is writable."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{p} is a file, not a folder", field=field)
    anc = p
    while not anc.exists():
        if anc.parent == anc:
            break
        anc = anc.parent
    if anc.exists() and not anc.is_dir():
        raise InputError(f"{p} lies below the file {anc}", field=field)
    if anc.exists() and not os.access(anc, os.W_OK | os.X_OK):
        raise InputError(f"{anc} is not writable", field=field)


_OUTPUT_SUFFIXES = frozenset({".rrd", ".json", ".csv", ".md", ".png", ".svg", ".pdf"})


def _output_file(e: Path) -> bool:
    return e.name in OUTPUT_NAMES or e.name.startswith(".") or (e.is_file() and e.suffix in _OUTPUT_SUFFIXES)


def _ours(folder: Path) -> bool:
    """Whether ``folder`` was written by ftcontrol (marker, or only files it writes)."""
    if (folder / MARKER).exists():
        return True
    for e in folder.iterdir():
        if _output_file(e):
            continue
        if e.is_dir() and not e.is_symlink() and all(_output_file(x) for x in e.iterdir()):
            continue  # a per-strategy sub-folder
        return False
    return True


LOCK_NAME = ".lock"
"""The lock file a campaign holds in its output folder (see
:class:`ftcontrol.experiments.campaign.provenance.FolderLock`)."""


def _locked(folder: Path) -> bool:
    """Whether another process holds ``folder/.lock`` (a campaign running there)."""
    path = folder / LOCK_NAME
    if not path.is_file():
        return False
    import fcntl

    with open(path, "a+", encoding="utf-8") as fh:
        try:
            fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return True
        fcntl.flock(fh.fileno(), fcntl.LOCK_UN)
    return False


def prepare_out_dir(
    path: str | Path, *, force: bool = False, resume: bool = False, create: bool = True, field: str = "--out"
) -> Path:
    """Check (and create) an explicit output folder before any work.

    Args:
        path: the folder.
        force: clear a folder holding results first (only one written by ftcontrol).
        resume: a campaign resuming into ``path``: existing results are expected.
        create: clear (``force``) and create the folder; False only checks (no change).

    Raises:
        InputError: ``path`` is a file, below a file, unwritable, holds files (without
        ``force`` / ``resume``), or ``force`` on a folder ftcontrol did not write.
    """
    p = Path(path)
    _check_writable(p, field)
    if p.is_dir() and not resume:
        entries = [e for e in p.iterdir() if e.name != MARKER]
        if entries:
            if not force:
                shown = ", ".join(sorted(e.name for e in entries)[:4]) + (", ..." if len(entries) > 4 else "")
                raise InputError(f"{p} already holds results ({shown}); use --force to replace them, or another --out",
                                 field=field)
            if _locked(p):
                raise InputError(f"{p} is in use by a running campaign (locked); not clearing it", field=field)
            if not _ours(p):
                raise InputError(f"{p} holds files ftcontrol did not write; not clearing it (choose another --out)",
                                 field=field)
            if not create:
                return p
            for e in entries:
                if e.is_dir() and not e.is_symlink():
                    shutil.rmtree(e)
                else:
                    e.unlink()
    if not create:
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {p}: {exc.strerror or exc}", field=field) from None
    if not resume:
        mark(p)
    return p
