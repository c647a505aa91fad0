"""Signals at the edges of a command (issue 20, items 6, 10, 11): during start-up (the
first moments, inside ``import mujoco``), during the final writes, and a stopped worker
pool that must never hang the process at exit."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, write_planar3r_scenario
from harness import pool_stop_script, signal_hook_script

STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


TRIGGERS = {
    "package": "ftcontrol.errors",  # imported by ftcontrol/__init__.py, just after the first lines
    "numpy": "numpy",  # the first heavy import (the old command line imported it first of all)
    "mujoco": "mujoco._enums",  # imported by mujoco._structs, inside mujoco._specs' native initialisation
}


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
@pytest.mark.parametrize("moment", list(TRIGGERS))
@pytest.mark.parametrize("launcher", ["script", "python -m"])
def test_a_signal_during_start_up(tmp_path: Path, sig: signal.Signals, moment: str, launcher: str) -> None:
    """A signal sent at a given import of the start-up (the process signals itself when that
    import begins; no timing involved). Old code: a SIGINT printed a KeyboardInterrupt
    traceback and SIGTERM / SIGHUP killed the process with no message until the command
    line had imported numpy and the rest (item 10), and a signal inside ``import mujoco``
    gave "ImportError: initialization failed". Now: the one line and the exit status, and
    nothing written."""
    sc = write_planar3r_scenario(tmp_path, duration=600.0)
    code = signal_hook_script(TRIGGERS[moment], sig.name[3:], str(tmp_path / "bin" / "ftcontrol"), script=launcher == "script")
    proc = subprocess.run([sys.executable, "-c", code, "run", str(sc), "--out", str(tmp_path / "o")], cwd=tmp_path,
                          env=_env(), text=True, capture_output=True, timeout=120)
    assert proc.returncode == STATUS[sig], proc.stderr
    assert proc.stderr.startswith("ftcontrol: interrupted") and proc.stderr.count("\n") == 1, proc.stderr
    assert not (tmp_path / "o").exists()


def test_a_signal_during_the_final_writes_is_reported_as_the_file_says(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """Old code: a signal while the final summary was being written printed "(summary marked
    incomplete)" while summary.json said complete (item 11). The final writes hold the
    signal; the line then says what the file says."""
    from ftcontrol.cli import main
    from ftcontrol.experiments import runner

    real = runner.summary_of

    def summary_of(sim, rec, status=None):  # type: ignore[no-untyped-def]
        if status is None:  # the final summary of a finished run: the signal arrives now
            os.kill(os.getpid(), signal.SIGTERM)
        return real(sim, rec, status)

    monkeypatch.setattr(runner, "summary_of", summary_of)
    sc = write_planar3r_scenario(tmp_path, duration=0.5)
    out = tmp_path / "o"
    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        code = main(["run", str(sc), "--out", str(out), "--json"])
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
    err = capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert code == 143 and summary["status"] == "complete" and summary["complete"] is True
    assert "incomplete" not in err and "complete results" in err, err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_a_stopped_pool_never_hangs_at_exit(tmp_path: Path) -> None:
    """Old code: a worker stopped while sending its result left the pool's manager thread
    waiting for the rest for ever, and the process hung at exit after printing
    "interrupted" (``compare`` stopped by SIGTERM, about 1 in 10; item 6)."""
    script = tmp_path / "pool.py"
    script.write_text(pool_stop_script())  # one worker, stopped half-way through its 8 MiB result
    for _ in range(2):
        proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=_env(), text=True,
                              capture_output=True, timeout=60)
        assert proc.returncode == 0 and proc.stdout == "stopped\n", proc.stderr


def test_the_program_ignores_stop_signals_once_its_work_is_done(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    """After the ftcontrol program's command returns (files written, exit status decided), a
    late stop signal must not kill it with the default action during interpreter shutdown
    (Python restores the default handlers then; a SIGHUP 2 s into a 2 s run killed it, exit
    -1, in the generated attacks): main leaves the stop signals ignored. Not so when main is
    called by a user's code (the test process keeps its handlers)."""
    import signal

    from ftcontrol import cli, startup

    saved = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    try:
        assert cli.main(["schema"]) == 0
        assert all(signal.getsignal(s) is not signal.SIG_IGN for s in saved)  # an import: nothing ignored
        monkeypatch.setattr(startup, "program", lambda: True)
        assert cli.main(["schema"]) == 0
        assert all(signal.getsignal(s) is signal.SIG_IGN for s in saved)
    finally:
        for s, h in saved.items():
            signal.signal(s, h)
