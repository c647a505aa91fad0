"""The ``ftcontrol`` command line.

Subcommands: ``analyze``, ``run``, ``compare``, ``campaign``, ``figures``, ``model from-dh``,
``model from-urdf``, ``scenario new``, ``schema``, ``risk``.
Every user mistake (bad file, field, option) prints one line ``ftcontrol: error: ...`` on
stderr and exits with status 2; a command stopped by SIGINT, SIGTERM or SIGHUP exits with
130, 143 or 129 after writing its partial results.
"""

from __future__ import annotations

import sys

import ftcontrol.io.signals as _signals
from ftcontrol import startup

if startup.holding:  # the program itself (not an import): signals held from its first line until main() reports them
    _signals.install(hold=True)

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
from collections.abc import Sequence  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import TYPE_CHECKING, Any  # noqa: E402

from ftcontrol.errors import DimensionError, InputError  # noqa: E402

if TYPE_CHECKING:
    import numpy as np

    from ftcontrol.io.analysis import analyze_report, print_summary
    from ftcontrol.sim.scenario import Scenario

__all__ = ["main", "build_parser", "analyze_report", "print_summary"]


def __getattr__(name: str) -> Any:
    if name in ("analyze_report", "print_summary"):  # re-exported, imported on first use (numpy, rich)
        from ftcontrol.io import analysis

        return getattr(analysis, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line and exit with status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"ftcontrol: error: {message} (see {self.prog} --help)\n")


# ---------------------------------------------------------------------- analyze
def _parse_matrix(text: str) -> np.ndarray:
    import numpy as np

    rows = [r for r in text.split(";")]
    try:
        vals = [[float(x) for x in r.replace(" ", ",").split(",") if x.strip()] for r in rows]
    except ValueError as exc:
        raise InputError(f"not a matrix of numbers ({exc}); use rows separated by ';', entries by ','", field="--jacobian") from None
    if not vals or any(len(r) == 0 for r in vals):
        raise InputError("empty row; use e.g. \"1,0,-1,0;0,1,0,-1\"", field="--jacobian")
    if len({len(r) for r in vals}) != 1:
        raise InputError(f"rows have different lengths {[len(r) for r in vals]}", field="--jacobian")
    A = np.asarray(vals, dtype=float)
    if not np.all(np.isfinite(A)):
        raise InputError("holds a NaN or infinite entry", field="--jacobian")
    if np.any(np.abs(A) > MAX_JACOBIAN_ENTRY):
        big = float(A.flat[int(np.argmax(np.abs(A)))])
        raise InputError(f"entry {big:g} is outside [-{MAX_JACOBIAN_ENTRY:g}, {MAX_JACOBIAN_ENTRY:g}] "
                         "(rescale the rows: the measures are ratios)", field="--jacobian")
    return A


MAX_JACOBIAN_ENTRY = 1e6
"""Largest |entry| of ``analyze --jacobian`` (beyond, the products of singular values overflow)."""


def _parse_q(text: str, n: int, names: Sequence[str]) -> np.ndarray:
    import numpy as np

    try:
        q = np.asarray([float(x) for x in text.split(",") if x.strip()], dtype=float)
    except ValueError as exc:
        raise InputError(f"not a comma-separated list of numbers ({exc})", field="--q") from None
    if q.size != n:
        raise DimensionError(f"expected {n} joint values ({', '.join(names)}), got {q.size}", field="--q")
    if not np.all(np.isfinite(q)):
        raise DimensionError("holds a NaN or infinite value", field="--q")
    return q


def _model_report(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    """The report of ``analyze MODEL.xml`` and a hint about the task (empty if none)."""
    from ftcontrol.core.kinematics import ArmKinematics, load_model
    from ftcontrol.io.analysis import TASK_TEXT, analyze_report, declared_task, slide_note
    from ftcontrol.resources import resolve_model

    from ftcontrol.sim.scenario import MAX_SCALE, MIN_SCALE

    if args.scale is not None and not (math.isfinite(args.scale) and MIN_SCALE <= args.scale <= MAX_SCALE):
        raise InputError(f"must be a length in [{MIN_SCALE:g}, {MAX_SCALE:g}] m (as [model].scale), got {args.scale}",
                         field="--scale")
    if args.task is not None and not args.task.strip():
        raise InputError("is empty; give pose, position, planar-xy or rows like x,y,rz", field="--task")
    if not args.model.startswith("package://"):  # a package:// URI is resolved by load_model
        args.model = str(resolve_model(args.model))  # a path, or a shipped model's name (kuka_iiwa14.xml)
    model = load_model(args.model, site=args.site)
    declared = declared_task(model)
    task = args.task or declared or "pose"
    joints = None if args.joints is None else [j.strip() for j in args.joints.split(",") if j.strip()]
    try:
        kin = ArmKinematics(model, args.site, task, args.scale, joints)
    except InputError as exc:
        src = f"{args.model} (custom text {TASK_TEXT})" if args.task is None and declared else args.model
        raise type(exc)(exc.detail, source=src, field=exc.field) from None
    if args.q is None:
        q = model.key_qpos[0][kin.qpos_ids] if model.nkey else model.qpos0[kin.qpos_ids]
    else:
        q = _parse_q(args.q, kin.n, kin.joint_names)
    st = kin.evaluate(q, hessian=False)
    rep = analyze_report(
        st.J, kin.joint_names, failures=args.failures, scale=kin.scale,
        extra={"model": str(args.model), "site": args.site, "task": str(kin.task), "q": [float(x) for x in q],
               "site_position": [float(x) for x in kin.forward(q)[0]], **slide_note(kin)},
    )
    hint = ""
    if args.task is None:
        hint = (f"task {task}, declared by the model" if declared else
                "task pose (6 rows; the model declares no task): use --task position or planar-xy for an arm that cannot orient")
        if not declared and rep["rank"] < rep["m"] and kin.n < rep["m"]:
            hint += f"; this arm has {kin.n} joints for {rep['m']} task rows"
    return rep, hint


def cmd_analyze(args: argparse.Namespace) -> int:
    from ftcontrol.io.analysis import analyze_report, print_analysis

    if (args.model is None) == (args.jacobian is None):
        raise InputError("give either a MODEL.xml or --jacobian \"...\" (not both)", field="analyze")
    hint = ""
    if args.jacobian is not None:
        J = _parse_matrix(args.jacobian)
        names = [f"j{i + 1}" for i in range(J.shape[1])]
        rep = analyze_report(J, names, failures=args.failures)
    else:
        rep, hint = _model_report(args)
    if args.json:
        print(json.dumps(rep, allow_nan=False))  # strict JSON: a value not computable is null (see "events")
    else:
        print_analysis(rep, task_hint=hint)
    return 0


# ---------------------------------------------------------------------- run
def _add_limit_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--limit", action="append", metavar="SPEC",
                        help="add a [[limits]] entry (repeatable): key=value pairs separated by ',', list items by ';', "
                        "e.g. 'type=joint-velocity,joints=j1;j3,max=0.05' (rad/s); types: joint-velocity, joint-box, "
                        "artificial, floor, or one registered with ftcontrol.register_limit")


def _with_limits(sc: Scenario, texts: list[str] | None) -> Scenario:
    """The scenario with the ``--limit`` entries added (:mod:`ftcontrol.sim.limit_option`)."""
    from ftcontrol.sim.limit_option import with_limit_options

    return with_limit_options(sc, texts)


def _resolve_scenario_path(arg: str | None) -> Path:
    """A scenario path, or a shipped scenario's name (``planar3r_hold``); None: the default scenario."""
    from ftcontrol.resources import resolve_scenario

    return resolve_scenario(arg)


def cmd_run(args: argparse.Namespace) -> int:
    from ftcontrol.control.strategies import get_strategy
    from ftcontrol.experiments.outputs import interrupted, out_maker, run_left
    from ftcontrol.experiments.runner import run_scenario
    from ftcontrol.io.analysis import print_summary
    from ftcontrol.sim.scenario import load_scenario

    sc = _with_limits(load_scenario(_resolve_scenario_path(args.scenario)), args.limit)
    if args.strategy is not None:
        get_strategy(args.strategy, field="--strategy")
    with out_maker(args.out, args.force, sc.display_name) as make:
        try:
            res = run_scenario(
                sc, strategy=args.strategy, out_dir=make, log=not args.no_log, spawn=args.spawn, connect=args.connect,
                progress=not args.json and sys.stderr.isatty(),
            )
        except KeyboardInterrupt as exc:
            return interrupted(exc, run_left(make.made))
    if args.json:
        print(json.dumps(res.summary, allow_nan=False))
    else:
        print_summary(res.summary)
        files = [str(p) for p in (res.rrd_path, res.summary_path) if p is not None]
        print("wrote " + ", ".join(files) + (f"  (replay: rerun {res.rrd_path})" if res.rrd_path else ""))
    return 0


# ---------------------------------------------------------------------- figures / model
def cmd_figures(args: argparse.Namespace) -> int:
    from ftcontrol.experiments.figures import MAX_RESOLUTION, MIN_RESOLUTION, write_figures
    from ftcontrol.experiments.outputs import out_maker

    if not MIN_RESOLUTION <= args.resolution <= MAX_RESOLUTION:
        raise InputError(f"must be in {MIN_RESOLUTION}..{MAX_RESOLUTION}, got {args.resolution}", field="--resolution")
    with out_maker(args.out, args.force, "figures") as make:  # checked now; locked while written
        paths = write_figures(make(), resolution=args.resolution)
    for p in paths:
        print(f"wrote {p}")
    return 0


def cmd_model_from_urdf(args: argparse.Namespace) -> int:
    from ftcontrol.io.model_files import write_urdf_mjcf

    print(f"wrote {write_urdf_mjcf(args.urdf, args.output, site=args.site)}")
    return 0


def cmd_scenario_new(args: argparse.Namespace) -> int:
    from ftcontrol.io.model_files import write_scenario_template

    print(f"wrote {write_scenario_template(args.name, args.output, template=args.template, force=args.force)}")
    return 0


def cmd_model_from_dh(args: argparse.Namespace) -> int:
    from ftcontrol.io.dh_mjcf import write_dh_model

    out = write_dh_model(args.table, args.output, modified=args.modified)
    print(f"wrote {out}")
    return 0


# ---------------------------------------------------------------------- compare / campaign
def _check_workers(workers: int) -> None:
    from ftcontrol.experiments.outputs import check_workers

    check_workers(workers)


def cmd_compare(args: argparse.Namespace) -> int:
    from ftcontrol.experiments.compare import compare_strategies, parse_strategies
    from ftcontrol.experiments.outputs import interrupted, out_maker
    from ftcontrol.sim.scenario import load_scenario

    sc = _with_limits(load_scenario(_resolve_scenario_path(args.scenario)), args.limit)
    strategies = parse_strategies(args.strategies)
    _check_workers(args.workers)
    with out_maker(args.out, args.force, f"compare-{sc.display_name}") as make:
        try:
            compare_strategies(sc, strategies, make, log=not args.no_log, workers=args.workers)
        except KeyboardInterrupt as exc:
            return interrupted(exc, f"partial results in {make.made or '(nothing written)'} "
                                    "(each <strategy>/summary.json says whether it is complete)")
    return 0


def cmd_campaign(args: argparse.Namespace) -> int:
    """``ftcontrol campaign``; 128 + signal after Ctrl-C / SIGTERM / SIGHUP (the finished cells are kept)."""
    from ftcontrol.experiments.campaign import resolve_campaign, run_campaign
    from ftcontrol.experiments.outputs import interrupted, prepare_campaign_out
    from ftcontrol.io.filenames import RESULTS_CSV
    from ftcontrol.sim.limit_option import check_limit_options
    from ftcontrol.sim.scenario import load_scenario

    _check_workers(args.workers)
    path = str(_resolve_scenario_path(args.scenario))
    limits = check_limit_options(load_scenario(path), args.limit) if args.limit else []
    out, finish = prepare_campaign_out(args.out, args.resume, args.force, path, args.backend)
    plan = resolve_campaign(
        path, strategies=args.strategies, joints=args.joints, times=args.times, failures=args.failures,
        seed=args.seed, seeds=args.seeds, out_dir=out, tasks=args.tasks, starts=args.starts,
        modes=args.modes, detection_delay=args.detection_delay, compare=args.compare, limits=limits,
    )
    plan.out_dir, lock = finish()  # locked until the campaign ends
    try:
        run_campaign(plan, workers=args.workers, backend=args.backend, address=args.address, resume=args.resume)
    except KeyboardInterrupt as exc:
        return interrupted(exc, f"finished cells are in {plan.out_dir / RESULTS_CSV} "
                                f"(continue with the same command, --out {plan.out_dir} --resume)")
    except InputError:
        lock.close(refused=True)  # a refused resume leaves nothing in the folder
        raise
    finally:
        lock.close()
    return 0


def cmd_risk(args: argparse.Namespace) -> int:
    """``ftcontrol risk``: the (joint x failure instant) risk map of a strategy's nominal motion."""
    from ftcontrol.control.strategies import get_strategy
    from ftcontrol.experiments.outputs import interrupted, out_maker
    from ftcontrol.experiments.risk import OracleJudge, SimulationJudge, risk_map, write_risk
    from ftcontrol.sim.scenario import load_scenario

    sc = load_scenario(_resolve_scenario_path(args.scenario))
    if args.strategy is not None:
        get_strategy(args.strategy, field="--strategy")
    judge = SimulationJudge() if args.judge == "simulation" else OracleJudge()
    with out_maker(args.out, args.force, f"risk-{sc.display_name}") as make:
        try:
            risk, nominal = risk_map(sc, args.strategy, instants=args.instants, judge=judge)
            paths = write_risk(risk, nominal, make(), log=not args.no_log)
        except KeyboardInterrupt as exc:
            return interrupted(exc, f"nothing complete written{f' in {make.made}' if make.made else ''}")
    print(f"{risk.scenario} [{risk.strategy}]: {int(risk.fatal.sum())} of {risk.survives.size} locks fatal "
          f"({len(risk.joint_names)} joints x {risk.times.size} instants, judge: {risk.judge})")
    for j, row in zip(risk.joint_names, risk.fatal):
        print(f"  {j}: {100 * row.mean():.0f}% of the instants fatal")
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def cmd_plan(args: argparse.Namespace) -> int:
    from ftcontrol.experiments.outputs import out_maker
    from ftcontrol.experiments.planning import plan_scenario
    from ftcontrol.sim.scenario import load_scenario

    sc = load_scenario(_resolve_scenario_path(args.scenario))
    with out_maker(args.out, args.force, f"plan-{sc.display_name}") as make:
        plan, path = plan_scenario(sc, make, samples=args.samples, candidates=args.candidates)
    seeds = "".join(f", {name} {score}" for name, score in plan.seed_scores.items())
    print(f"{sc.display_name}: the plan survives {plan.score} of {plan.locks} single locks (the min-norm nominal "
          f"{plan.nominal_score}{seeds}); planning time {plan.planning_time:.1f} s; wrote {path}")
    return 0


def cmd_schema(args: argparse.Namespace) -> int:
    import json

    from ftcontrol.sim.schema_doc import scenario_json_schema, schema_markdown

    sys.stdout.write(schema_markdown() if args.markdown else json.dumps(scenario_json_schema(), indent=2) + "\n")
    return 0


# ---------------------------------------------------------------------- parser
def _add_analyze(sub: Any) -> None:
    a = sub.add_parser("analyze", help="fault-tolerance measures of a model at a configuration, or of a raw Jacobian",
                       description="Report w, r_i, w_i per joint, rank, redundancy, intolerant joints and (K >= 2) every K-set's r_F.")
    a.add_argument("model", nargs="?", help="MJCF or URDF model file, or the name of a shipped model (e.g. kuka_iiwa14.xml)")
    a.add_argument("--jacobian", help='raw matrix, rows separated by ";", e.g. "1,0,-1,0;0,1,0,-1"; entries within +-1e6')
    a.add_argument("--site", default="ee", help="end-effector site, or a body / URDF link (default: ee)")
    a.add_argument("--joints", help="comma list of the arm's joints (default: the hinge and slide joints from the root "
                   "to the site, gripper joints excluded)")
    a.add_argument("--q", help="joint angles q1,q2,... in rad (default: first keyframe, else qpos0)")
    a.add_argument("--task", help="pose | position | planar-xy | rows like x,y,rz (default: the model's declared "
                   "task, custom text ftcontrol_task, else pose)")
    a.add_argument("--scale", type=float, help="length L (m) dividing the linear rows, 1e-3..1e3 (default: the arm's reach)")
    a.add_argument("--failures", type=int, default=1, metavar="K",
                   help="also report every K-joint failure set (K >= 2; at most 50000 sets C(n, K))")
    a.add_argument("--json", action="store_true", help="print one JSON object")
    a.set_defaults(func=cmd_analyze)


def _add_run(sub: Any) -> None:
    from ftcontrol.control.strategies import strategy_names

    r = sub.add_parser("run", help="simulate a scenario and log it to Rerun",
                       description="Run a scenario (default: the shipped iiwa_pose_circle.toml); writes DIR/run.rrd and DIR/summary.json.")
    r.add_argument("scenario", nargs="?", help="scenario TOML file, or the name of a shipped scenario (default: iiwa_pose_circle)")
    r.add_argument("--strategy", metavar="NAME", choices=strategy_names(),
                   help=f"override [controller].strategy ({', '.join(strategy_names())})")
    r.add_argument("--out", help="output folder (default: a fresh runs/<scenario name>/<timestamp>)")
    r.add_argument("--force", action="store_true", help="replace the results already in --out")
    r.add_argument("--no-log", action="store_true", help="do not write the Rerun recording")
    r.add_argument("--spawn", action="store_true", help="open the Rerun viewer and stream the run to it live")
    r.add_argument("--connect", metavar="URL", help="stream the run live to a running viewer (rerun+http://host:port/proxy)")
    r.add_argument("--json", action="store_true", help="print the summary as JSON")
    _add_limit_option(r)
    r.set_defaults(func=cmd_run)


def _add_compare(sub: Any) -> None:
    c = sub.add_parser("compare", help="run one scenario under several strategies; table, plots, recordings")
    c.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    c.add_argument("--strategies", default="all", help="comma list or 'all' (default: all)")
    c.add_argument("--out", help="output folder (default: a fresh runs/compare-<scenario>/<timestamp>)")
    c.add_argument("--force", action="store_true", help="replace the results already in --out")
    c.add_argument("--no-log", action="store_true", help="do not write Rerun recordings")
    c.add_argument("--workers", type=int, default=1, help="parallel worker processes (default 1)")
    _add_limit_option(c)
    c.set_defaults(func=cmd_compare)


def _add_campaign(sub: Any) -> None:
    from ftcontrol.experiments.campaign import BACKENDS

    g = sub.add_parser("campaign", help="failure-injection campaign over strategies x joints x failure times")
    g.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    g.add_argument("--strategies", default="all", help="comma list or 'all'")
    g.add_argument("--joints", default="all", help="'all' or comma list of joint names")
    g.add_argument("--times", default="5", help="N evenly spaced failure times over the path, or t1,t2,... in s")
    g.add_argument("--failures", type=int, default=1, choices=[1, 2], help="joints failing per cell (1 or 2)")
    g.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    g.add_argument("--backend", default="local", choices=list(BACKENDS), help="local processes or a Ray cluster")
    g.add_argument("--address", help="Ray cluster address (default: start a local one)")
    g.add_argument("--out", help="output folder (default: a fresh runs/campaign-<scenario>/<timestamp>; "
                   "with --resume: the newest one)")
    g.add_argument("--force", action="store_true", help="replace the results already in --out (not with --resume)")
    g.add_argument("--seed", type=int, default=0, help="base seed (default 0)")
    g.add_argument("--seeds", type=int, default=1,
                   help="seeds per cell (run-to-run spread; default 1): a seed draws the start noise ([initial].noise; "
                        "a --tasks variant has none) and the global start search's samples; more than 1 is refused "
                        "where neither exists (every seed would repeat the same run)")
    g.add_argument("--tasks", type=int, default=0, metavar="N",
                   help="draw N task variants of the scenario's path from --seed (random start pose, start "
                        "configuration, size and orientation, checked reachable); default 0: the scenario's own task")
    g.add_argument("--starts", default="scenario",
                   help="start configurations to compare: comma list of scenario (as given), local, global "
                        "(mode = optimize with that search); default scenario")
    g.add_argument("--modes", default="locked",
                   help="failure modes to compare: comma list of locked (braked at once), free (swings until "
                        "detected, then braked); default locked")
    g.add_argument("--detection-delay", type=float, default=None, metavar="S",
                   help="seconds from a failure to its detection, for every mode (default: 0 for locked, "
                        "0.2 for free: how long a free joint swings before its brake engages)")
    g.add_argument("--compare", metavar="A:B,...",
                   help="the pre-specified comparisons, arm:reference pairs (e.g. relative-maximin@global:relative-maximin); "
                        "default: every strategy against min-norm (other starts/modes against the first)")
    g.add_argument("--resume", action="store_true", help="redo only the cells missing from --out")
    _add_limit_option(g)
    g.set_defaults(func=cmd_campaign)


def _add_risk(sub: Any) -> None:
    from ftcontrol.control.strategies import strategy_names

    k = sub.add_parser("risk", help="risk map: which joint locks at which instant are fatal under a strategy's motion",
                       description="Run the scenario without its failures (the nominal motion of --strategy) and judge a "
                       "lock of every joint at each of K instants: survivable or fatal. Writes DIR/risk.json, "
                       "DIR/risk_map.png, DIR/summary.json and DIR/run.rrd (the run with the risk map plotted).")
    k.add_argument("scenario", nargs="?", help="scenario TOML file, or the name of a shipped scenario (default: iiwa_pose_circle)")
    k.add_argument("--strategy", metavar="NAME", choices=strategy_names(),
                   help=f"the nominal motion's strategy (default: [controller].strategy; {', '.join(strategy_names())})")
    k.add_argument("--instants", type=int, default=40, metavar="K", help="failure instants t_k = k T / K (default 40)")
    k.add_argument("--judge", choices=("oracle", "simulation"), default="oracle",
                   help="oracle: the reachability oracle (default, seconds); simulation: one simulated run per cell (slow)")
    k.add_argument("--out", help="output folder (default: a fresh runs/risk-<scenario>/<timestamp>)")
    k.add_argument("--force", action="store_true", help="replace the results already in --out")
    k.add_argument("--no-log", action="store_true", help="do not write the Rerun recording")
    k.set_defaults(func=cmd_risk)


def _add_plan(sub: Any) -> None:
    pl = sub.add_parser("plan", help="plan a failure-tolerant nominal motion over the whole path (ft-plan); writes plan.json")
    pl.add_argument("scenario", help="scenario TOML file, or the name of a shipped scenario")
    pl.add_argument("--out", help="output folder (default: a fresh runs/plan-<scenario>/<timestamp>)")
    pl.add_argument("--force", action="store_true", help="replace the results already in --out")
    pl.add_argument("--samples", type=int, help="path intervals (layers) of the plan (default 48)")
    pl.add_argument("--candidates", type=int, help="configurations kept per layer (default: 8 per degree of redundancy, at most 24)")
    pl.set_defaults(func=cmd_plan)


def _add_tools(sub: Any) -> None:
    f = sub.add_parser("figures", help="reproduce Fig. 3 and Fig. 4 of the paper (planar 3R)")
    f.add_argument("--out", default="figures", help="output folder (default: figures)")
    f.add_argument("--force", action="store_true", help="replace the results already in --out")
    f.add_argument("--resolution", type=int, default=361, help="grid points per axis, 3..1001 (default 361)")
    f.set_defaults(func=cmd_figures)

    mo = sub.add_parser("model", help="model tools")
    msub = mo.add_subparsers(dest="model_command", metavar="SUBCOMMAND")
    msub.required = True
    dh = msub.add_parser("from-dh", help="build an MJCF arm from a DH table (CSV with columns a,d,alpha,theta)")
    dh.add_argument("table", help="CSV file: a regular file of at most 1 MiB and 100 rows (joints)")
    dh.add_argument("-o", "--output", required=True, help="output MJCF file")
    dh.add_argument("--modified", action="store_true", help="the table is modified (proximal, Craig) DH")
    dh.set_defaults(func=cmd_model_from_dh)

    ur = msub.add_parser("from-urdf", help="write the MJCF ftcontrol simulates for a URDF (meshes resolved, servos added)")
    ur.add_argument("urdf", help="URDF file")
    ur.add_argument("-o", "--output", required=True, help="output MJCF file")
    ur.add_argument("--site", help="also add a site at this link's frame (the end effector)")
    ur.set_defaults(func=cmd_model_from_urdf)

    sn = sub.add_parser("scenario", help="scenario tools")
    ssub = sn.add_subparsers(dest="scenario_command", metavar="SUBCOMMAND")
    ssub.required = True
    new = ssub.add_parser("new", help="start a scenario of your own from a shipped one (a template to edit)")
    new.add_argument("name", help="the scenario's name; written to NAME.toml unless -o is given")
    new.add_argument("--from", dest="template", help="shipped scenario to copy (default: iiwa_pose_circle)")
    new.add_argument("-o", "--output", help="output file (default: NAME.toml)")
    new.add_argument("--force", action="store_true", help="replace an existing output file")
    new.set_defaults(func=cmd_scenario_new)

    sc = sub.add_parser("schema", help="print the JSON Schema of a scenario file (or, --markdown, a reference)")
    sc.add_argument("--markdown", action="store_true", help="print a Markdown reference of every table and key")
    sc.set_defaults(func=cmd_schema)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``ftcontrol`` command."""
    from ftcontrol import __version__

    p = _Parser(
        prog="ftcontrol",
        description="Fault-tolerant redundancy resolution for redundant arms: the fault-tolerance measures of "
        "Roberts & Maciejewski (1996), a QP controller that climbs them in MuJoCo, locked-joint failures, Rerun logs.",
    )
    p.add_argument("--version", action="version", version=f"ftcontrol {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for add in (_add_analyze, _add_run, _add_compare, _add_campaign, _add_plan, _add_risk, _add_tools):
        add(sub)
    return p


def one_line(text: str) -> str:
    """``text`` as one line: control characters (a newline or a NUL in a file name, a
    library's multi-line message) written as escapes (``\\n``, ``\\x00``)."""
    return "".join(c if c.isprintable() or c == " " else repr(c)[1:-1] for c in text)


_COMMAND_MODULES: dict[str, tuple[str, ...]] = {"run": ("ftcontrol.experiments.runner",), "compare": (
    "ftcontrol.experiments.compare",), "campaign": ("ftcontrol.experiments.campaign",), "analyze": (
    "ftcontrol.core.kinematics", "ftcontrol.io.analysis"), "figures": ("ftcontrol.experiments.figures",),
    "plan": ("ftcontrol.experiments.planning",), "risk": ("ftcontrol.experiments.risk",)}


def _import_command(args: argparse.Namespace) -> None:
    """Import the modules the command needs (MuJoCo, the solvers, Ray, ...) inside the start-up."""
    import contextlib
    import importlib

    for module in (*_COMMAND_MODULES.get(args.command, ()), "ftcontrol.experiments.outputs"):
        importlib.import_module(module)
    if getattr(args, "backend", None) == "ray":
        with contextlib.suppress(ImportError):  # not installed: the command says so in one line
            importlib.import_module("ray")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftcontrol`` console script.

    SIGINT, SIGTERM and SIGHUP stop a command alike (exit status 130, 143, 129).
    """
    from ftcontrol.io.signals import exit_status, ignore_stop_signals, pending, start_up

    try:
        with start_up():  # signals held (and raised at the end) while the command's modules are imported
            parser = build_parser()
            args = parser.parse_args(argv)
            _import_command(args)
        return int(args.func(args))
    except InputError as exc:
        print(f"ftcontrol: error: {one_line(str(exc))}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print("ftcontrol: interrupted", file=sys.stderr)
        return exit_status(exc)
    except BrokenPipeError:  # e.g. `ftcontrol analyze ... | head`: stop quietly
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (RecursionError, OSError) as exc:  # input nested too deeply, a full disk, a folder removed under us
        from ftcontrol.experiments.outputs import environment_error

        print(f"ftcontrol: error: {one_line(environment_error(exc))}", file=sys.stderr)
        return 2
    finally:
        # Exiting after a signal, or the ftcontrol program itself exiting with its work done: a
        # (second or late) stop signal is ignored from here, else it would kill the process with
        # the default action during interpreter shutdown (Python restores the default handlers
        # then), after every file was written and the exit status decided.
        if pending() is not None or startup.program():
            ignore_stop_signals()


if __name__ == "__main__":
    sys.exit(main())
