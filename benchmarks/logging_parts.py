"""Where a default run's recording time goes, and what it leaves behind in the process.

Usage::

    PYTHONPATH=. python benchmarks/logging_parts.py [--pairs 100] [--runs 30] [--only ablation|parts|tail|threads]
        [--variants "full,separate process"]

Four measurements of the default scenario's recording, in this process:

* ``ablation``: interleaved rounds of an unlogged run and logged runs with parts of the
  recording left out (``full``; ``no blueprint``: neither the blueprint nor its camera;
  ``no arm``: ``geometry=False``, neither the arm's geometry nor its body poses; ``open and
  close only``: the recording opened, its properties sent, closed), and logged runs with the
  same recording made elsewhere (``static part first``: the arm's geometry, the fixed bodies,
  the target path and the blueprint, its camera on the arm's start and the path, sent when
  the recording opens, before the simulation, instead of with the first chunk; ``separate
  process``: the recording made by the helper process of :mod:`ftcontrol.io.recorder`, what
  ``run_scenario`` does by default once the helper is ready; every other variant records in
  this process, ``recorder="thread"``). Per variant the median and quartiles over ``--pairs`` rounds of (logged -
  unlogged) wall time: what each part costs a run, with whatever it costs on other threads.
* ``parts``: medians over ``--runs`` logged runs of the wall time of the recording's steps
  on the threads they run on (opening, the chunk and its parts, the closing part on the
  simulating thread; the summary's computation, which overlaps the closing; the wait for
  the file at the end; the file's closing on the recording thread); each summed over its
  calls in a run (``summary_of`` runs twice: the "running" summary and the final one).
* ``tail``: what the helper process does after a run's last step, which the run waits for
  (:func:`tail`): the last chunk, the closing and, within it, the file's footer, over
  ``--runs`` interleaved rounds of the full recording, one without the arm and one without
  the blueprint.
* ``threads``: OS threads and peak RSS after every tenth of ``--runs`` more logged runs
  (Rerun kept two streams per run before they were released).

The parts are timed by wrapping the methods of the recording's classes (a few
microseconds each); the ablation patches them out for its variants and puts them back.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import resource
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import numpy as np  # noqa: E402

from ftcontrol.experiments import runner  # noqa: E402
from ftcontrol.io import rerun_flush, rerun_stream  # noqa: E402
from ftcontrol.io.blueprint import frame_points  # noqa: E402
from ftcontrol.io.rerun_arm import framing_points, replay_kinematics  # noqa: E402
from ftcontrol.sim.scenario import default_scenario_path, load_scenario  # noqa: E402

Streamer = rerun_stream.RecordingStreamer


@contextlib.contextmanager
def _patched(obj: Any, **attrs: Any) -> Iterator[None]:
    old = {k: getattr(obj, k) for k in attrs}
    for k, v in attrs.items():
        setattr(obj, k, v)
    try:
        yield
    finally:
        for k, v in old.items():
            setattr(obj, k, v)


def _no_arm() -> contextlib.AbstractContextManager[None]:
    init = Streamer.__init__

    def without_geometry(self: Any, *a: Any, **k: Any) -> None:
        init(self, *a, **{**k, "geometry": False})

    return _patched(Streamer, __init__=without_geometry)


def _open_close_only() -> contextlib.AbstractContextManager[None]:
    def send(self: Any, record: Any, start: int, stop: int, events: Any = (), *, flush: bool = True) -> None:
        self.sent = stop

    def finish(self: Any, *, complete: bool, steps: int, wait: bool = True) -> None:
        self._properties(complete=complete, steps=steps)
        if wait:
            self._close_file()
        else:
            self._io.submit(self._finalize)

    return _patched(Streamer, send=send, finish=finish)


_START_Q: list[Any] = [None]  # the start configuration of the simulation built last


class _StaticFirst(Streamer):  # type: ignore[misc, valid-type]
    """The streamer sending its static part and blueprint when it opens (``static part first``)."""

    def __init__(self, *a: Any, **k: Any) -> None:
        super().__init__(*a, **k)
        replay = replay_kinematics(self.model, self.kin, np.asarray(_START_Q[0], dtype=float).reshape(1, -1),
                                   self._replay)
        super()._first_chunk(None, 0, 0, replay)  # type: ignore[arg-type]  # the runner gives the path
        self._frame_pts.append(framing_points(self.model, self.kin, replay, samples=1, body_ids=self._arm_ids))
        self._view.reframe(frame_points(np.concatenate(self._frame_pts, axis=0)))
        self._early = True

    def _first_chunk(self, *a: Any) -> None:
        """Sent already."""

    def _send_view(self) -> None:
        if self._early:  # the first chunk's: sent already (the closing one re-frames the camera)
            self._early = False
            return
        super()._send_view()


def _static_first() -> contextlib.AbstractContextManager[Any]:
    build = runner.build_simulation

    def remember_start(*a: Any, **k: Any) -> Any:
        sim = build(*a, **k)
        _START_Q[0] = sim.q0
        return sim

    stack = contextlib.ExitStack()
    stack.enter_context(_patched(runner, build_simulation=remember_start))
    stack.enter_context(_patched(rerun_stream, RecordingStreamer=_StaticFirst))
    return stack


VARIANTS: dict[str, Callable[[], contextlib.AbstractContextManager[None]]] = {
    "full": contextlib.nullcontext,
    "no blueprint": lambda: _patched(Streamer, _send_view=lambda self: None),
    "no arm": _no_arm,
    "open and close only": _open_close_only,
    "static part first": _static_first,
    "separate process": contextlib.nullcontext,
}
DEFAULT_VARIANTS = [v for v in VARIANTS if v != "separate process"]
"""What ``--variants`` defaults to: the separate process is measured on its own (``--variants
"full,separate process"``), as its process shares the machine's two cores with every run."""


def _run(sc: Any, out: Path, log: bool, variant: str = "full") -> float:
    """One run; every variant but the separate process records in this process (where the
    patches apply)."""
    t0 = time.perf_counter()
    runner.run_scenario(sc, out_dir=out, log=log, recorder="process" if variant == "separate process" else "thread")
    return time.perf_counter() - t0


def _quartiles(x: list[float]) -> tuple[float, float, float]:
    s = sorted(x)
    return s[len(s) // 4], statistics.median(s), s[(3 * len(s)) // 4]


def ablation(sc: Any, tmp: Path, pairs: int, variants: list[str]) -> dict[str, Any]:
    """Median and quartiles of (logged variant - unlogged) wall time, in seconds."""
    names = ["off", *variants]
    for v in names:  # warm-up: imports, caches, compiled kernels
        with VARIANTS.get(v, contextlib.nullcontext)():
            _run(sc, tmp / f"warm-{v}", v != "off", v)
    diff: dict[str, list[float]] = {v: [] for v in variants}
    off: list[float] = []
    for k in range(pairs):
        t: dict[str, float] = {}
        for v in names if k % 2 == 0 else names[::-1]:  # no order bias
            with VARIANTS.get(v, contextlib.nullcontext)():
                t[v] = _run(sc, tmp / f"{k}-{v}", v != "off", v)
        off.append(t["off"])
        for v in variants:
            diff[v].append(t[v] - t["off"])
    out: dict[str, Any] = {"off_s": statistics.median(off)}
    for v, d in diff.items():
        q25, med, q75 = _quartiles(d)
        out[v] = {"median_s": med, "q25_s": q25, "q75_s": q75}
    return out


_TIMED = {Streamer: ("__init__", "send", "_first_chunk", "_send_bodies", "_send_points", "_send_failures",
                     "_send_series", "_send_styles", "_send_view", "finish", "wait"),
          rerun_flush.RecordingSink: ("close",)}


def parts(sc: Any, tmp: Path, runs: int) -> dict[str, float]:
    """Median wall time per run (seconds) of each timed step (summed over its calls in a run)."""
    per_run: dict[str, list[float]] = {}
    acc: dict[str, float] = {}

    def timed(name: str, f: Callable[..., Any]) -> Callable[..., Any]:
        def g(*a: Any, **k: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                acc[name] = acc.get(name, 0.0) + time.perf_counter() - t0
        return g

    with contextlib.ExitStack() as stack:
        for cls, methods in _TIMED.items():
            label = "sink." if cls is rerun_flush.RecordingSink else ""
            stack.enter_context(_patched(cls, **{m: timed(label + m, getattr(cls, m)) for m in methods}))
        stack.enter_context(_patched(runner, summary_of=timed("summary_of", runner.summary_of)))
        _run(sc, tmp / "parts-warm", True)
        for k in range(runs):
            acc.clear()
            _run(sc, tmp / f"parts-{k}", True)
            for name, t in acc.items():
                per_run.setdefault(name, []).append(t)
    return {name: statistics.median(t) for name, t in per_run.items()}


TAIL_VARIANTS: dict[str, dict[str, Any]] = {"full": {}, "no arm": {"geometry": False}, "no blueprint": {}}


def tail(sc: Any, tmp: Path, rounds: int) -> dict[str, dict[str, float]]:
    """The helper process's closing, replayed in this process (the helper runs the same
    streamer on rows it is handed): the default run's trace (simulated once, unlogged) goes
    to a recording as the helper gets it, 60 % of the rows, a pause, the rest, then the
    closing. Medians (seconds) over ``rounds`` interleaved rounds of each variant of
    :data:`TAIL_VARIANTS` (``no blueprint``: neither the blueprint nor its camera): the last
    chunk (``send``), the closing (``finish``: properties, marks, the flushes and the file's
    closing) and the file's closing alone (``footer``: Rerun writes the footer)."""
    res = runner.run_scenario(sc, out_dir=None, log=False)
    sim, rec = res.simulation, res.record
    cut = rec.size * 6 // 10
    early = [e for e in rec.failures if e.time <= rec.t[cut - 1]]
    args = dict(model=sim.model, model_path=sim.scenario.model_path, kinematics=sim.kinematics, recording_name="tail",
                target_path_points=sim.path.positions(400), expected_steps=sim.control_steps)
    footer: list[float] = []
    close = rerun_flush.RecordingSink.close

    def timed_close(self: Any, *a: Any, **k: Any) -> None:
        t0 = time.perf_counter()
        close(self, *a, **k)
        footer.append(time.perf_counter() - t0)

    names = list(TAIL_VARIANTS)
    times: dict[str, dict[str, list[float]]] = {v: {"send": [], "finish": [], "footer": []} for v in names}
    with _patched(rerun_flush.RecordingSink, close=timed_close):
        for k in range(rounds + 2):  # two rounds of warm-up
            for v in names if k % 2 == 0 else names[::-1]:
                st = Streamer(tmp / f"tail-{k}-{v}.rrd", **args, **TAIL_VARIANTS[v])
                st.defer_release = True
                if v == "no blueprint":
                    st._send_view = lambda: None
                st.send(rec, 0, cut, early)
                time.sleep(0.02)  # the helper waits for the run's end
                t0 = time.perf_counter()
                st.send(rec, cut, rec.size, rec.failures)
                t1 = time.perf_counter()
                footer.clear()
                st.finish(complete=True, steps=rec.size)
                t2 = time.perf_counter()
                st.release()
                if k >= 2:
                    for name, t in (("send", t1 - t0), ("finish", t2 - t1), ("footer", footer[0])):
                        times[v][name].append(t)
    return {v: {name: statistics.median(t) for name, t in d.items()} for v, d in times.items()}


def threads(sc: Any, tmp: Path, runs: int) -> list[dict[str, int]]:
    """OS threads and peak RSS (MB) after every tenth of ``runs`` logged runs."""
    out = []
    for k in range(runs):
        runner.run_scenario(sc, out_dir=tmp / f"threads-{k}", log=True, recorder="thread")
        if k % max(1, runs // 10) == 0 or k == runs - 1:
            out.append({"runs": k + 1, "threads": len(os.listdir("/proc/self/task")),
                        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pairs", type=int, default=100, help="interleaved rounds of the ablation (default 100)")
    ap.add_argument("--runs", type=int, default=30, help="logged runs timed part by part, and for the threads")
    ap.add_argument("--only", choices=("ablation", "parts", "tail", "threads"), help="one of the four measurements")
    ap.add_argument("--variants", help="comma-separated ablation variants (default: all but the separate process): " + ", ".join(VARIANTS))
    args = ap.parse_args()
    sc = load_scenario(default_scenario_path())
    with tempfile.TemporaryDirectory(prefix="ftcontrol-logging-") as tmp:
        if args.only in (None, "ablation"):
            variants = DEFAULT_VARIANTS if args.variants is None else [v.strip() for v in args.variants.split(",")]
            unknown = [v for v in variants if v not in VARIANTS]
            if unknown:
                ap.error(f"--variants: unknown {', '.join(unknown)} (known: {', '.join(VARIANTS)})")
            ab = ablation(sc, Path(tmp), args.pairs, variants)
            print(f"ablation over {args.pairs} interleaved rounds (unlogged run: median {ab['off_s'] * 1e3:.1f} ms)")
            for v in variants:
                r = ab[v]
                print(f"  {v:20s} +{r['median_s'] * 1e3:5.1f} ms ({r['median_s'] / ab['off_s']:+.1%}); "
                      f"quartiles {r['q25_s'] * 1e3:+.1f} / {r['q75_s'] * 1e3:+.1f} ms")
        if args.only in (None, "parts"):
            print(f"parts of a logged run, medians over {args.runs} runs")
            for name, t in parts(sc, Path(tmp), args.runs).items():
                print(f"  {name:20s} {t * 1e3:6.2f} ms")
        if args.only in (None, "tail"):
            print(f"the helper's closing replayed in this process, medians over {args.runs} interleaved rounds")
            for v, r in tail(sc, Path(tmp), args.runs).items():
                print(f"  {v:14s} last chunk {r['send'] * 1e3:5.2f} ms, closing {r['finish'] * 1e3:5.2f} ms "
                      f"(of which the file's footer {r['footer'] * 1e3:5.2f} ms)")
        if args.only in (None, "threads") and os.path.isdir("/proc/self/task"):
            print("threads and peak RSS after logged runs")
            for row in threads(sc, Path(tmp), args.runs):
                print(f"  {row['runs']:4d} runs: {row['threads']:4d} threads, peak RSS {row['peak_rss_mb']} MB")


if __name__ == "__main__":
    main()
