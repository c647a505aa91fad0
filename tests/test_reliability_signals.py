"""Kill real ``ftcontrol`` processes and check what is left (issue 8, "Signals").

Each test starts the real command line in a subprocess on a planar 3R scenario long enough
to be interrupted (60 s of simulated time), waits until the run has started (its
``summary.json`` says ``"status": "running"``), waits a random moment (seeded, so runs are
reproducible), sends the signal and checks: the exit status, that the process ends within a
few seconds, that every file is readable, that the partial results are marked partial and
that no temporary file is left.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from conftest import ROOT, write_planar3r_scenario
from ftcontrol.io.rerun_read import read_series, read_text_log

pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")

STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143, signal.SIGHUP: 129}
RNG = random.Random(8)


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT)}


def _start(args: list[str], cwd: Path) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, "-m", "ftcontrol.cli", *args], cwd=cwd, env=_env(), text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True)


def _wait_running(summary: Path, proc: subprocess.Popen[str], timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            if json.loads(summary.read_text())["status"] == "running":
                return
        except (OSError, ValueError, KeyError):
            pass
        time.sleep(0.05)
    raise AssertionError("the run did not start")


def _no_temp_files(folder: Path) -> None:
    left = [p.name for p in folder.rglob("*") if ".tmp" in p.name or p.name.endswith(".partial.rrd")]
    assert not left, left


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP], ids=lambda s: s.name)
def test_run_stopped_by_signal_writes_partial_results(tmp_path: Path, sig: signal.Signals) -> None:
    sc = write_planar3r_scenario(tmp_path, duration=600.0)  # long enough to be running when killed
    out = tmp_path / "out"
    proc = _start(["run", str(sc), "--out", str(out)], tmp_path)
    _wait_running(out / "summary.json", proc)
    time.sleep(RNG.uniform(0.3, 1.5))
    sent = time.monotonic()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=20)
    assert time.monotonic() - sent < 10.0, "the run must stop within a few seconds"
    assert proc.returncode == STATUS[sig], err
    assert "Traceback" not in err and "interrupted" in err
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False and s["status"] == "interrupted" and s["task_completed"] is False
    assert 0 < s["control_steps"] < 60000  # stopped before the end of the 600 s run
    t, w = read_series(out / "run.rrd", "measures/w")
    assert t.size == s["control_steps"]  # the whole partial run is in the recording
    assert np.all(np.diff(t) > 0)
    assert read_text_log(out / "run.rrd")[-1] == "run interrupted: recording incomplete"
    _no_temp_files(out)


def test_second_ctrl_c_does_not_corrupt(tmp_path: Path) -> None:
    sc = write_planar3r_scenario(tmp_path, duration=600.0)  # long enough to be running when killed
    out = tmp_path / "out"
    proc = _start(["run", str(sc), "--out", str(out)], tmp_path)
    _wait_running(out / "summary.json", proc)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.01)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 130 and "Traceback" not in err, err
    s = json.loads((out / "summary.json").read_text())
    assert s["complete"] is False
    t, _ = read_series(out / "run.rrd", "measures/w")
    assert t.size == s["control_steps"]
    _no_temp_files(out)


def test_sigkill_loses_at_most_the_last_chunk(tmp_path: Path) -> None:
    sc = write_planar3r_scenario(tmp_path, duration=600.0)  # long enough to be running when killed
    out = tmp_path / "out"
    proc = _start(["run", str(sc), "--out", str(out)], tmp_path)
    _wait_running(out / "summary.json", proc)
    time.sleep(2.5)
    started = json.loads((out / "summary.json").read_text())
    proc.kill()
    proc.communicate(timeout=20)
    assert started["status"] == "running" and started["complete"] is False  # never looks finished
    partial = out / "run.partial.rrd"
    assert partial.is_file() and not (out / "run.rrd").exists()
    t, _ = read_series(partial, "measures/w")  # readable without its footer
    assert t.size >= 100, "chunks of 1 s of simulated time reach the file while the run goes on"
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-9)


def test_campaign_stopped_by_sigterm_ends_every_worker(tmp_path: Path) -> None:
    sc = write_planar3r_scenario(tmp_path, duration=200.0)  # long enough to be running when killed
    out = tmp_path / "camp"
    proc = _start(["campaign", str(sc), "--strategies", "min-norm,relative-maximin", "--times", "3", "--workers", "2",
                   "--out", str(out)], tmp_path)
    deadline = time.monotonic() + 60
    while not (out / "campaign.json").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(2.0)
    children = _children(proc.pid)
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - sent < 10.0
    assert proc.returncode == 143 and "Traceback" not in err, err
    time.sleep(0.5)
    assert not [p for p in children if _alive(p)], "every worker process ends"
    assert "--resume" in err


def _children(pid: int) -> list[int]:
    out = subprocess.run(["ps", "-o", "pid=", "--ppid", str(pid)], capture_output=True, text=True).stdout
    return [int(x) for x in out.split()]


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return stat.exists() and stat.read_text().split()[2] != "Z"


def test_workers_end_when_the_parent_is_killed(tmp_path: Path) -> None:
    sc = write_planar3r_scenario(tmp_path, duration=200.0)  # long enough to be running when killed
    out = tmp_path / "camp"
    proc = _start(["campaign", str(sc), "--strategies", "min-norm,relative-maximin", "--times", "3", "--workers", "2",
                   "--out", str(out)], tmp_path)
    deadline = time.monotonic() + 60
    children: list[int] = []
    while time.monotonic() < deadline and len(children) < 2:
        time.sleep(0.2)
        children = [c for c in _children(proc.pid) if _cmdline(c) and b"resource_tracker" not in _cmdline(c)]
    assert children, "workers started"
    if sys.platform.startswith("linux"):  # forked from the campaign process (its imports and caches), not spawned
        assert all(_cmdline(c) == _cmdline(proc.pid) for c in children)
    proc.kill()
    proc.wait(timeout=20)  # (not communicate: the workers hold the pipes until they end)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(c) for c in children):
        time.sleep(0.2)
    assert not [c for c in children if _alive(c)], "workers watch their parent and end"
    proc.communicate(timeout=20)


KILLS = 8


def test_sigkill_at_random_moments_including_the_final_writes(tmp_path: Path) -> None:
    """SIGKILL a short run at seeded random moments from start-up to the end (so some kills
    land in the final writes): whatever is left is readable and never claims more than it has.
    A summary is valid JSON; one that says complete has its readable ``run.rrd`` with every
    step; a recording (partial or final) reads back with increasing times."""
    sc = write_planar3r_scenario(tmp_path, duration=1.5)
    probe = tmp_path / "probe"
    t0 = time.monotonic()
    done = _start(["run", str(sc), "--out", str(probe)], tmp_path)
    done.communicate(timeout=120)
    total = time.monotonic() - t0  # the whole command, start-up and final writes included
    kinds: set[str] = set()
    for k in range(KILLS):
        out = tmp_path / f"out{k}"
        proc = _start(["run", str(sc), "--out", str(out)], tmp_path)
        time.sleep(RNG.uniform(0.5, 1.1) * total)
        proc.kill()
        proc.communicate(timeout=20)
        summary = out / "summary.json"
        if summary.exists():
            s = json.loads(summary.read_text())  # never torn (atomic replace)
            kinds.add(s["status"])
            if s["status"] == "complete":
                t, _ = read_series(out / "run.rrd", "measures/w")
                assert t.size == s["control_steps"] and s["complete"] is True
            else:
                assert s["complete"] is False
        for rrd in (out / "run.rrd", out / "run.partial.rrd"):
            if rrd.exists() and rrd.stat().st_size:
                try:
                    t, _ = read_series(rrd, "measures/w")
                except KeyError:  # killed before the first chunk: a readable header, no series yet
                    continue
                assert t.size == 0 or np.all(np.diff(t) > 0)
    print(f"SIGKILL outcomes: {sorted(kinds)}")
    assert kinds, "some kill left a summary"


def _mount_tiny(path: Path) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    res = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", str(path)], capture_output=True)
    return res.returncode == 0


def test_full_disk_is_a_one_line_error(tmp_path: Path) -> None:
    """A run whose output folder fills up (a 64 KiB tmpfs) ends with exit 2 and one
    ``ftcontrol: error:`` line saying the recording could not be written, not a traceback,
    and neither hangs nor aborts (Rerun's file writer dies at a random point of the stream:
    three runs, each on a fresh full disk)."""
    sc = write_planar3r_scenario(tmp_path, duration=6.0)
    for attempt in range(3):
        disk = tmp_path / f"tiny{attempt}"
        if os.geteuid() != 0 or not _mount_tiny(disk):
            pytest.skip("needs root and tmpfs mounts to make a full disk")
        try:
            proc = subprocess.run([sys.executable, "-m", "ftcontrol.cli", "run", str(sc), "--out", str(disk / "out")],
                                  cwd=tmp_path, env=_env(), capture_output=True, text=True, timeout=120)
            ours = [ln for ln in proc.stderr.splitlines() if ln.startswith("ftcontrol:")]
            assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
            assert len(ours) == 1 and "disk" in ours[0], proc.stderr
        finally:
            subprocess.run(["umount", str(disk)], capture_output=True)
