"""Output folders and interruption reports of the commands (``run``, ``compare``, ``campaign``,
``figures``).

:func:`out_maker` checks ``--out`` before any work and returns the function that claims
the folder once the inputs are validated (``--out``, cleared with ``--force``, else a fresh
``runs/<label>/<timestamp>``; its lock is taken first and held until the command ends, see
:mod:`ftcontrol.io.outdir`); :func:`campaign_out` adds ``--resume`` (the newest default
folder when no ``--out``); :func:`interrupted` prints the one line after a stop signal and
returns the exit status.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from ftcontrol.errors import InputError
from ftcontrol.io.filenames import CAMPAIGN_JSON, SUMMARY_JSON
from ftcontrol.io.outdir import OutputLock, check_out_dir, claim_out_dir, default_out_dir, latest_dir, safe_label
from ftcontrol.io.signals import exit_status

__all__ = ["OutMaker", "run_left", "campaign_out", "check_workers", "environment_error", "interrupted", "out_maker", "prepare_campaign_out"]


class OutMaker:
    """Claims the output folder once (:meth:`__call__`: made, locked, cleared with ``force``,
    marked); :attr:`made` is it, or None. The lock is held until :meth:`close` (a ``with``
    block)."""

    def __init__(self, out: str | None, force: bool, label: str) -> None:
        self.out, self.force, self.label = out, force, label
        self.made: Path | None = None
        self.lock: OutputLock | None = None
        if out is not None:
            check_out_dir(out, force=force)  # empty, a file, below a file, unwritable, holding results, not ours

    def __call__(self) -> Path:
        if self.made is None:
            folder = Path(self.out) if self.out is not None else default_out_dir(self.label)
            self.lock = claim_out_dir(folder, force=self.force and self.out is not None)
            self.made = folder
        return self.made

    def close(self) -> None:
        """Release the folder's lock."""
        if self.lock is not None:
            self.lock.close()
            self.lock = None

    def __enter__(self) -> OutMaker:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def out_maker(out: str | None, force: bool, label: str) -> OutMaker:
    """Check ``out`` now; the returned callable creates the folder (see :class:`OutMaker`)."""
    return OutMaker(out, force, label)


def campaign_out(out: str | None, resume: bool, force: bool, label: str) -> Path | None:
    """The campaign folder: ``out`` (checked); with ``resume`` and no ``out`` the newest
    default one; None: a fresh default folder is to be made after validation. A resumed
    folder must hold a ``campaign.json`` (a file, not a link), checked before anything is
    written there."""
    folder: Path | None = None
    if out is not None:
        folder = check_out_dir(out, force=force and not resume, resume=resume)
    elif resume:
        folder = latest_dir(Path("runs"), safe_label(label))
    if resume and folder is not None:
        man = folder / CAMPAIGN_JSON
        if not folder.is_dir() or man.is_symlink() or not man.is_file():
            raise InputError(f"nothing to resume: no campaign.json in {folder} (run without --resume)", field="--out")
    return folder


_NAMES = {130: "SIGINT", 143: "SIGTERM", 129: "SIGHUP"}


def interrupted(exc: BaseException, where: str, print_line: Callable[[str], None] | None = None) -> int:
    """Print ``ftcontrol: interrupted (<signal>); <where>`` on stderr; return ``128 + signum``."""
    code = exit_status(exc)
    line = f"ftcontrol: interrupted ({_NAMES.get(code, 'signal')}); {where}"
    (print_line or (lambda s: print(s, file=sys.stderr)))(line)
    return code


def prepare_campaign_out(
    out: str | None, resume: bool, force: bool, scenario_path: str, backend: str
) -> tuple[Path | None, Callable[[], tuple[Path, OutputLock]]]:
    """``(folder for the plan, function claiming it after validation)`` of a campaign:
    ``--out`` checked now, claimed (locked, cleared with ``--force``) later; else a fresh
    default folder (with ``--resume``: the newest). The claim returns the folder and its
    lock (held until closed). The Ray backend is checked now too."""
    from ftcontrol.sim.scenario import load_scenario

    if backend == "ray":
        from ftcontrol.experiments.campaign.ray_backend import require_ray

        require_ray()
    label = f"campaign-{load_scenario(scenario_path).display_name}"
    folder = campaign_out(out, resume, force, label)

    def finish() -> tuple[Path, OutputLock]:
        made = default_out_dir(label) if folder is None else folder
        return made, claim_out_dir(made, force=force and folder is not None and not resume, resume=resume)

    return folder, finish


def run_left(folder: Path | None) -> str:
    """What an interrupted run left, as its ``summary.json`` says (so that the line printed
    and the file agree: a signal during the final writes of a finished run leaves complete
    results)."""
    import json

    if folder is None:
        return "nothing written"
    try:
        status = json.loads((folder / SUMMARY_JSON).read_text(encoding="utf-8")).get("status")
    except (OSError, ValueError, AttributeError):
        status = None
    if status == "complete":
        return f"the run had finished: complete results in {folder}"
    if status is None:
        return f"partial results in {folder} (no summary written)"
    return f"partial results in {folder} (summary marked {status})"


def environment_error(exc: BaseException) -> str:
    """One line for an error of the environment (an OSError) or a too deeply nested input."""
    if isinstance(exc, RecursionError):
        return "input nested too deeply"
    filename = getattr(exc, "filename", None)
    where = f": {filename}" if filename else ""
    return f"{getattr(exc, 'strerror', None) or exc}{where}"


def check_workers(workers: int) -> None:
    """``--workers`` in ``1 .. MAX_WORKERS``."""
    from ftcontrol.experiments.campaign.plan import MAX_WORKERS

    if not 1 <= workers <= MAX_WORKERS:
        raise InputError(f"must be in 1..{MAX_WORKERS}, got {workers}", field="--workers")
