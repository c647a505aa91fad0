"""Text that the tests and the benchmarks both run: a short planar 3R scenario file, the
import-hook script that signals a command at a given import of its start-up, and the script
that stops a worker pool's workers while they send their results.

Imported by ``tests/conftest.py`` (and through it by the tests) and by
``benchmarks/attacks_inputs.py`` and ``benchmarks/attacks_outdir.py`` (which put ``tests/``
on ``sys.path``); it imports neither ftcontrol nor a test module, so imports stay one way.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

__all__ = ["PLANAR3R", "planar3r_scenario_text", "pool_stop_script", "signal_hook_script", "write_planar3r_scenario"]

PLANAR3R = Path(__file__).resolve().parents[1] / "models" / "planar3r.xml"
"""The shipped planar 3R model."""


def planar3r_scenario_text(
    *,
    name: str = "p3",
    model: str = PLANAR3R.as_posix(),
    seed: int | None = None,
    duration: float = 1.0,
    offset: str = "[-0.1, 0.1, 0.0]",
    settle: float = 0.2,
    strategy: str | None = None,
    rate: float | None = None,
    noise: float | None = None,
    failures: Sequence[tuple[str, float]] = (),
) -> str:
    """A planar 3R scenario: a straight line of ``duration`` s by ``offset`` (m) from
    ``q = (0, 1.5, -1)`` (``model`` by absolute path), tables in the order name, seed,
    ``[model]``, ``[path]``, ``[controller]`` (only with a ``strategy`` or ``rate``),
    ``[initial]`` (``noise``: seeded start noise, rad) and one ``[[failures]]`` lock per
    ``(joint, time)``."""
    text = f'name = "{name}"\n' + ("" if seed is None else f"seed = {seed}\n")
    text += f'[model]\npath = "{model}"\nsite = "ee"\ntask = "planar-xy"\n'
    text += f'[path]\ntype = "line"\nduration = {duration}\noffset = {offset}\nsettle = {settle}\n'
    if strategy is not None or rate is not None:
        text += "[controller]\n" + ("" if strategy is None else f'strategy = "{strategy}"\n')
        text += "" if rate is None else f"rate = {rate}\n"
    text += '[initial]\nmode = "q"\nq = [0.0, 1.5, -1.0]\n' + ("" if noise is None else f"noise = {noise}\n")
    for joint, time in failures:
        text += f'[[failures]]\njoint = "{joint}"\ntime = {time}\n'
    return text


def write_planar3r_scenario(folder: Path, **keys: Any) -> Path:
    """:func:`planar3r_scenario_text` written to ``folder/<name>.toml`` (folder made)."""
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / f"{keys.get('name', 'p3')}.toml"
    p.write_text(planar3r_scenario_text(**keys))
    return p


_HOOK = """
import os, signal, sys
class Kill:
    def find_spec(self, name, path=None, target=None):
        if name == {module!r}:
            sys.meta_path.remove(self)
            os.kill(os.getpid(), signal.SIG{sig})
        return None
sys.meta_path.insert(0, Kill())
if {script!r}:  # as the console script pip writes
    sys.argv = [{argv0!r}, *sys.argv[1:]]
    from ftcontrol.cli import main
    sys.exit(main())
else:  # as python -m ftcontrol.cli
    import runpy
    sys.orig_argv = [sys.executable, "-m", "ftcontrol.cli", *sys.argv[1:]]
    sys.argv = ["ftcontrol.cli", *sys.argv[1:]]
    runpy.run_module("ftcontrol.cli", run_name="__main__", alter_sys=True)
"""


def signal_hook_script(module: str, signal_name: str, argv0: str, *, script: bool) -> str:
    """``python -c`` code that runs the ``ftcontrol`` command line (its arguments those of
    the ``python -c`` call) and sends the process ``SIG<signal_name>`` (``"INT"``, ``"TERM"``,
    ``"HUP"``) when the import of ``module`` begins: as the console script ``argv0`` pip
    writes (``script``) or as ``python -m ftcontrol.cli``. No timing involved."""
    return _HOOK.format(module=module, sig=signal_name, argv0=argv0, script=script)


_POOL = """
import os, signal, time
from multiprocessing import connection
from ftcontrol.experiments.workers import start_pool, stop_pool

PARENT = os.getpid()
real_send = connection.Connection._send


def send(self, buf, *args):
    # in a worker, a big message (its result) is stopped part-way: SIGTERM after {fraction} of it
    if os.getpid() != PARENT and len(buf) > 2**20:
        real_send(self, buf[: int(len(buf) * {fraction})], *args)
        os.kill(os.getpid(), signal.SIGTERM)
    real_send(self, buf, *args)


connection.Connection._send = send


def big(n):
    return b"x" * n


if __name__ == "__main__":
    pool = start_pool({workers}, "fork")
    futs = [pool.submit(big, {size}) for _ in range({workers})]
    time.sleep(2.0)
    stop_pool(pool)
    print("stopped", flush=True)
"""


def pool_stop_script(*, fraction: float = 0.5, workers: int = 1, size: int = 8 * 2**20) -> str:
    """A Python script that starts a forked pool of ``workers`` (ftcontrol's
    ``start_pool``), lets each send a ``size``-byte result and stops each with SIGTERM after
    ``fraction`` of it is sent, then stops the pool (``stop_pool``) and prints ``stopped``:
    it must exit 0 and never hang."""
    return _POOL.format(fraction=fraction, workers=workers, size=size)
