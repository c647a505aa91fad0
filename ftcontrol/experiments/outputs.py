"""Output folders and interruption reports of the commands (``run``, ``compare``, ``campaign``).

:func:`out_maker` checks ``--out`` before any work and returns the function that creates
the folder once the inputs are validated (``--out``, cleared with ``--force``, else a fresh
``runs/<label>/<timestamp>``, see :mod:`ftcontrol.io.outdir`); :func:`campaign_out` adds
``--resume`` (the newest default folder when no ``--out``); :func:`interrupted` prints the
one line after a stop signal and returns the exit status.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

from ftcontrol.io.outdir import default_out_dir, latest_dir, prepare_out_dir, safe_label
from ftcontrol.io.signals import exit_status

__all__ = ["OutMaker", "campaign_out", "check_workers", "environment_error", "interrupted", "out_maker", "prepare_campaign_out"]


class OutMaker:
    """Creates the output folder once (:meth:`__call__`); :attr:`made` is it, or None."""

    def __init__(self, out: str | None, force: bool, label: str) -> None:
        self.out, self.force, self.label = out, force, label
        self.made: Path | None = None
        if out:
            prepare_out_dir(out, force=force, create=False)  # a file, below a file, unwritable, holding results

    def __call__(self) -> Path:
        if self.made is None:
            self.made = prepare_out_dir(self.out, force=self.force) if self.out else default_out_dir(self.label)
        return self.made


def out_maker(out: str | None, force: bool, label: str) -> OutMaker:
    """Check ``out`` now; the returned callable creates the folder (see :class:`OutMaker`)."""
    return OutMaker(out, force, label)


def campaign_out(out: str | None, resume: bool, force: bool, label: str) -> Path | None:
    """The campaign folder: ``out`` (checked); with ``resume`` and no ``out`` the newest
    default one; None: a fresh default folder is to be made after validation."""
    if out:
        prepare_out_dir(out, force=force and not resume, resume=resume, create=False)
        return Path(out)
    if resume:
        return latest_dir(Path("runs"), safe_label(label))
    return None


_NAMES = {130: "SIGINT", 143: "SIGTERM", 129: "SIGHUP"}


def interrupted(exc: BaseException, where: str, print_line: Callable[[str], None] | None = None) -> int:
    """Print ``ftcontrol: interrupted (<signal>); <where>`` on stderr; return ``128 + signum``."""
    code = exit_status(exc)
    line = f"ftcontrol: interrupted ({_NAMES.get(code, 'signal')}); {where}"
    (print_line or (lambda s: print(s, file=sys.stderr)))(line)
    return code


def prepare_campaign_out(
    out: str | None, resume: bool, force: bool, scenario_path: str, backend: str
) -> tuple[Path | None, Callable[[], Path]]:
    """``(folder for the plan, function making it after validation)`` of a campaign:
    ``--out`` checked now, cleared with ``--force`` later; else a fresh default folder
    (with ``--resume``: the newest). The Ray backend is checked now too."""
    from ftcontrol.sim.scenario import load_scenario

    if backend == "ray":
        from ftcontrol.experiments.campaign.ray_backend import require_ray

        require_ray()
    label = f"campaign-{load_scenario(scenario_path).display_name}"
    folder = campaign_out(out, resume, force, label)

    def finish() -> Path:
        if folder is None:
            return default_out_dir(label)
        if not resume:
            prepare_out_dir(folder, force=force)
        return folder

    return folder, finish


def environment_error(exc: BaseException) -> str:
    """One line for an error of the environment (an OSError) or a too deeply nested input."""
    if isinstance(exc, RecursionError):
        return "input nested too deeply"
    filename = getattr(exc, "filename", None)
    where = f": {filename}" if filename else ""
    return f"{getattr(exc, 'strerror', None) or exc}{where}"


def check_workers(workers: int) -> None:
    """``--workers`` in ``1 .. MAX_WORKERS``."""
    from ftcontrol.errors import InputError
    from ftcontrol.experiments.campaign.plan import MAX_WORKERS

    if not 1 <= workers <= MAX_WORKERS:
        raise InputError(f"must be in 1..{MAX_WORKERS}, got {workers}", field="--workers")
