"""Output folders: fresh default folders, one writer per folder, ``--force`` on ftcontrol's
own files only, safe labels.

* :func:`default_out_dir` is ``runs/<label>/<timestamp>`` (a new folder for every run,
  comparison or campaign, so running a command twice never fails and never mixes files),
  with a ``runs/<label>/latest`` symbolic link to the newest one (a regular file of that
  name is left alone: no link then).
* :func:`check_out_dir` checks an explicit ``--out`` before any work: it must not be empty,
  a file, lie below a file or be unwritable; a folder that already holds files is refused
  unless ``force``, and ``force`` is refused unless the folder is ftcontrol's
  (:func:`foreign_entry`): it holds the :data:`MARKER` file and nothing but the names
  ftcontrol writes (:data:`OUTPUT_NAMES`, ``heatmap_<strategy>.png``, the temporary files of
  :mod:`ftcontrol.io.atomic`) and per-strategy sub-folders holding only a run's files. No
  symbolic link is followed or deleted.
* :func:`claim_out_dir` makes the folder, takes its lock (:class:`OutputLock`, an
  exclusive ``flock`` on ``.lock``, opened without following a link), checks it again under
  the lock, clears it (``force``: only the files listed above) and marks it. Every command
  that writes a folder claims it first, so two commands never write one folder: the second
  is refused with one line.
* :func:`safe_label` turns a scenario name into one plain file-name component.

Every error is an :class:`~ftcontrol.errors.InputError` naming the option.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import os
import re
import stat
from collections.abc import Iterator
from pathlib import Path

from ftcontrol.errors import InputError

__all__ = [
    "LOCK_NAME", "MARKER", "OUTPUT_NAMES", "RUN_NAMES", "OutputLock", "check_out_dir", "claim_out_dir",
    "default_out_dir", "foreign_entry", "latest_dir", "locked", "mark", "open_in_out_dir", "prepare_out_dir",
    "read_in_out_dir", "remove_temporaries", "safe_label",
]

MARKER = ".ftcontrol-output"
"""Empty file marking a folder written by ftcontrol (``--force`` clears only such folders)."""

LOCK_NAME = ".lock"
"""The lock file every writing command holds in its output folder (:class:`OutputLock`)."""

RUN_NAMES: frozenset[str] = frozenset({"run.rrd", "run.partial.rrd", "summary.json"})
"""The files of one run (``ftcontrol run``'s folder; a comparison's ``<strategy>/`` folders)."""

OUTPUT_NAMES: frozenset[str] = frozenset({
    MARKER, LOCK_NAME, *RUN_NAMES,
    "summary.csv", "summary.md", "min_r.png", "w.png", "tracking_error.png",  # compare
    "results.csv", "campaign.json", "report.md", "report.json", "tolerance_curve.png",  # campaign
    "fig3_min_reduced_manipulability.png", "fig4_min_relative_manipulability.png", "planar3r_grid.csv",  # figures
    "plan.json",  # plan
    "risk.json", "risk_map.png",  # risk
})
"""Names ftcontrol writes into an output folder (besides ``heatmap_<strategy>.png`` and the
per-strategy sub-folders)."""

_LABEL_BAD = re.compile(r"[^A-Za-z0-9._+=@-]+")
_HEATMAP = re.compile(r"heatmap_[A-Za-z0-9._+=@-]+\.png")
_TEMP = re.compile(r"\.(?P<name>[^/]+)\.[A-Za-z0-9_]+\.tmp(\.[A-Za-z0-9]+)?")  # ftcontrol.io.atomic's temporaries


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
    if not link.is_symlink() or not link.is_dir():
        raise InputError(f"nothing to resume: no {link} link to a folder (give --out)", field="--out")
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
    """Point ``base/latest`` at ``name``; a ``latest`` that is not a symbolic link (a user's
    file or folder) is left alone."""
    link, tmp = base / "latest", base / f".latest.{os.getpid()}"
    if os.path.lexists(link) and not link.is_symlink():
        return
    with contextlib.suppress(OSError):
        if tmp.is_symlink():
            tmp.unlink()
    try:
        os.symlink(name, tmp)
        os.replace(tmp, link)
    except OSError:  # e.g. a file system without symbolic links: no link
        with contextlib.suppress(OSError):
            if tmp.is_symlink():
                tmp.unlink()


def mark(folder: Path) -> None:
    """Write the :data:`MARKER` file into ``folder`` (never through a link)."""
    with contextlib.suppress(FileExistsError):
        os.close(os.open(Path(folder) / MARKER, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o644))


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


def _is_file(p: Path) -> bool:
    """A regular file, not a symbolic link."""
    try:
        return stat.S_ISREG(os.lstat(p).st_mode)
    except OSError:
        return False


def _output_name(name: str, names: frozenset[str]) -> bool:
    if name in names or (names is OUTPUT_NAMES and _HEATMAP.fullmatch(name) is not None):
        return True
    m = _TEMP.fullmatch(name)
    return m is not None and _output_name(m.group("name"), names)


def foreign_entry(folder: Path) -> str | None:
    """Why ``folder`` is not wholly ftcontrol's (the first thing it did not write), or None.

    ftcontrol's folder holds the :data:`MARKER` file (a regular file) and only regular files
    named as ftcontrol names its files, and sub-folders (no links) holding only a run's files
    (:data:`RUN_NAMES`)."""
    folder = Path(folder)
    if not _is_file(folder / MARKER):
        return f"it has no {MARKER} marker"
    for e in sorted(folder.iterdir()):
        if _is_file(e) and _output_name(e.name, OUTPUT_NAMES):
            continue
        if e.is_dir() and not e.is_symlink() and safe_label(e.name) == e.name and not _output_name(e.name, OUTPUT_NAMES):
            bad = [x.name for x in sorted(e.iterdir()) if not (_is_file(x) and _output_name(x.name, RUN_NAMES))]
            if not bad:
                continue
            return f"{e.name}/{bad[0]}"
        return e.name + ("/" if e.is_dir() else "")
    return None


def _clear(folder: Path) -> None:
    """Delete ftcontrol's files in ``folder`` (checked by :func:`foreign_entry`), keeping the
    marker and the lock; sub-folders are emptied file by file, then removed."""
    for e in folder.iterdir():
        if e.name in (MARKER, LOCK_NAME):
            continue
        if e.is_dir() and not e.is_symlink():
            for x in e.iterdir():
                x.unlink()
            e.rmdir()
        else:
            e.unlink()


def _entries(p: Path) -> list[str]:
    """The names in ``p`` besides the marker and the lock (sorted)."""
    return sorted(e.name for e in p.iterdir() if e.name not in (MARKER, LOCK_NAME))


class OutputLock:
    """An exclusive, non-blocking ``flock`` on ``folder/.lock`` (released on :meth:`close` or
    when the process ends). The file is opened without following a symbolic link.

    Raises:
        InputError: another process holds it, or ``.lock`` is a link or not a file (field ``--out``).
    """

    def __init__(self, folder: Path, field: str = "--out") -> None:
        import fcntl

        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.made = not os.path.lexists(self.path)  # the lock file is new (made for this lock)
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
        except OSError as exc:
            if exc.errno == errno.ELOOP:
                raise InputError(f"{self.path} is a symbolic link; ftcontrol writes nothing through a link "
                                 "(remove it, or use another --out)", field=field) from None
            raise InputError(f"cannot open {self.path}: {exc.strerror or exc}", field=field) from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise InputError(f"{self.path} is not a regular file", field=field)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise InputError(f"{self.folder} is in use by another ftcontrol command (locked); wait for it or use "
                             "another --out", field=field) from None
        self.fd: int | None = fd
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)

    def close(self, refused: bool = False) -> None:
        """Release the lock. The lock file stays (removing it would race with a waiter),
        except when ``refused``: a lock file made for a folder that is not ftcontrol's (no
        marker; the command refused it) is removed, so a refusal leaves nothing behind."""
        if self.fd is not None:
            if refused and self.made and not _is_file(self.folder / MARKER):
                with contextlib.suppress(OSError):
                    os.unlink(self.path)
            if _CLAIMED.get(_key(self.folder)) is self:
                del _CLAIMED[_key(self.folder)]
            with contextlib.suppress(OSError):
                os.close(self.fd)
            self.fd = None

    def __enter__(self) -> OutputLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


_CLAIMED: dict[str, OutputLock] = {}
"""The folders this process's command has claimed (:func:`claim_out_dir`), by real path."""


def _key(folder: Path) -> str:
    return os.path.realpath(folder)


@contextlib.contextmanager
def locked(folder: Path, field: str = "--out") -> Iterator[OutputLock]:
    """The lock of ``folder`` for a block: the one this process's command claimed
    (:func:`claim_out_dir`), else one taken now and released at the end."""
    held = _CLAIMED.get(_key(folder))
    if held is not None and held.fd is not None:
        yield held
        return
    with OutputLock(folder, field) as lock:
        yield lock


def _lock_busy(folder: Path) -> bool:
    """Whether another process holds ``folder/.lock`` (opened read-only, never through a link)."""
    import fcntl

    try:
        fd = os.open(Path(folder) / LOCK_NAME, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC)
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)
    return False


def _check_entries(p: Path, *, force: bool, resume: bool, field: str, held: bool = False) -> None:
    """Refuse a folder holding results (without ``force`` / ``resume``), and ``force`` on a
    folder that is not ftcontrol's; a ``.lock`` that is a link is refused."""
    link = next((e for e in sorted(p.iterdir()) if e.is_symlink() and _output_name(e.name, OUTPUT_NAMES)), None)
    if link is not None:
        raise InputError(f"{link} is a symbolic link; ftcontrol opens nothing through a link in its output folder "
                         "(remove it, or use another --out)", field=field)
    entries = _entries(p)
    if not entries or resume:
        return
    if not force:
        shown = ", ".join(entries[:4]) + (", ..." if len(entries) > 4 else "")
        raise InputError(f"{p} already holds results ({shown}); use --force to replace them, or another --out",
                         field=field)
    if not held and _lock_busy(p):
        raise InputError(f"{p} is in use by another ftcontrol command (locked); not clearing it", field=field)
    why = foreign_entry(p)
    if why is not None:
        raise InputError(f"{p} holds files ftcontrol did not write ({why}); --force clears only a folder "
                         "ftcontrol made: nothing deleted (choose another --out)", field=field)


def check_out_dir(path: str | Path, *, force: bool = False, resume: bool = False, field: str = "--out") -> Path:
    """Check an explicit output folder before any work (nothing is changed).

    Raises:
        InputError: ``path`` is empty, a file, below a file, unwritable, holds files (without
        ``force`` / ``resume``), ``force`` on a folder ftcontrol did not write, or its lock
        file is a link.
    """
    if not str(path).strip():
        raise InputError("is empty; give a folder (or leave --out out for a fresh runs/... folder)", field=field)
    p = Path(path)
    _check_writable(p, field)
    if p.is_dir():
        _check_entries(p, force=force, resume=resume, field=field)
    return p


def claim_out_dir(path: str | Path, *, force: bool = False, resume: bool = False, field: str = "--out") -> OutputLock:
    """Make ``path``, take its lock, check it again under the lock, clear it (``force``),
    mark it (unless ``resume``). The lock is held until :meth:`OutputLock.close` (or the
    process ends); :func:`locked` hands it to this process's writers.

    A refused claim changes nothing in the folder (a ``.lock`` made for it is removed again
    when the folder is not ftcontrol's).

    Raises:
        InputError: see :func:`check_out_dir`; another process holds the lock.
    """
    p = check_out_dir(path, force=force, resume=resume, field=field)
    if resume and not p.is_dir():
        raise InputError(f"nothing to resume: no folder {p}", field=field)
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create {p}: {exc.strerror or exc}", field=field) from None
    lock = OutputLock(p, field)
    try:
        _check_entries(p, force=force, resume=resume, field=field, held=True)
        if force and _entries(p) and not resume:
            _clear(p)
        if not resume:
            mark(p)
    except BaseException:
        lock.close(refused=True)
        raise
    _CLAIMED[_key(p)] = lock
    return lock


def prepare_out_dir(
    path: str | Path, *, force: bool = False, resume: bool = False, create: bool = True, field: str = "--out"
) -> Path:
    """Check (and, ``create``, clear and create) an explicit output folder: :func:`check_out_dir`,
    then :func:`claim_out_dir` with the lock released at once (for callers that write no
    more than one command at a time; the commands hold the lock while they write)."""
    if not create:
        return check_out_dir(path, force=force, resume=resume, field=field)
    claim_out_dir(path, force=force, resume=resume, field=field).close()
    return Path(path)


def open_in_out_dir(path: str | Path, flags: int, mode: int = 0o644, field: str = "--out") -> int:
    """``os.open`` of a file in an output folder that never follows a symbolic link: a link
    planted at ``path`` is refused (:class:`InputError`), not written or read through."""
    try:
        return os.open(path, flags | os.O_NOFOLLOW | os.O_CLOEXEC, mode)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise InputError(f"{path} is a symbolic link; ftcontrol opens nothing through a link in its output "
                             "folder (remove it, or use another --out)", field=field) from None
        raise


def read_in_out_dir(path: str | Path, field: str = "--out") -> bytes:
    """The bytes of a file in an output folder, read without following a link (see
    :func:`open_in_out_dir`); OSError if it cannot be read (FileNotFoundError if absent)."""
    with os.fdopen(open_in_out_dir(path, os.O_RDONLY, field=field), "rb") as fh:
        return fh.read()


def remove_temporaries(folder: str | Path) -> list[str]:
    """Remove the temporary files :mod:`ftcontrol.io.atomic` left in ``folder`` (a writer
    killed before it could remove its own: a worker stopped with SIGKILL); returns their
    names. Only regular files named as those temporaries are removed."""
    removed = []
    with contextlib.suppress(OSError):
        for e in Path(folder).iterdir():
            m = _TEMP.fullmatch(e.name)
            if m is not None and _output_name(m.group("name"), OUTPUT_NAMES) and _is_file(e):
                with contextlib.suppress(OSError):
                    e.unlink()
                    removed.append(e.name)
    return removed
