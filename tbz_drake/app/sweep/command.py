"""``tbz-drake sweep``'s handler: a new sweep, or a resumed one, of the scenario the arguments
name, on the executor they choose, into its store (:mod:`tbz_drake.app.sweep.store`)."""

import sys
import time

from tbz_drake.app.commands import first_line, load_args
from tbz_drake.app.interrupt import Interrupted
from tbz_drake.app.progress import SweepProgress
from tbz_drake.app.sweep.execution import dask_address, execute
from tbz_drake.app.sweep.sampling import SweepConfig, make_tasks
from tbz_drake.app.sweep.store import SweepStore, done_keys
from tbz_drake.app.sweep.summary import format_table, summarize
from tbz_drake.app.sweep.summary import write_outputs as write_sweep_outputs
from tbz_drake.arms import ARM_TYPES
from tbz_drake.controllers import controller_variants
from tbz_drake.provenance import provenance
from tbz_drake.scenario import dump_scenario, load_scenario


def sweep_command(args):
    if args.resume:
        return _resume(args)
    if args.scenario is None:
        raise SystemExit("tbz-drake: sweep needs a scenario file (or --resume DIR)")
    scenario = load_args(args)  # a clear one-line error for a bad file, before any worker starts
    if not scenario.arm.in_process:
        here = ", ".join(f"!{t.__name__}" for t in ARM_TYPES if t.in_process)
        raise SystemExit(f"tbz-drake: sweep: !{type(scenario.arm).__name__} is one arm, in real "
                         f"time, outside this process; sweep an arm simulated here (arm: {here})")
    variants = controller_variants()
    controllers = tuple(c.strip() for c in args.controllers.split(",") if c.strip())
    bad = [c for c in controllers if c not in variants]
    if bad or not controllers:
        raise SystemExit(f"tbz-drake: --controllers: unknown controller {bad[0] if bad else ''!r}"
                         f"; choose from {', '.join(variants)}")
    if not 0 <= args.depth < 1:
        raise SystemExit(f"tbz-drake: --depth: must be from 0 to below 1, got {args.depth:g}")
    if args.tilt < 0 or args.tilt >= 90:
        raise SystemExit(f"tbz-drake: --tilt: must be from 0 to 90 deg, got {args.tilt:g}")
    if args.runs < 1 or args.workers < 1:
        raise SystemExit("tbz-drake: --runs and --workers must be at least 1")
    _check_executor(args)
    config = SweepConfig(runs=args.runs, controllers=controllers, focal=args.focal,
                         principal=args.principal, skew=args.skew, rotation=args.rotation,
                         start=args.start, seed=args.seed, tilt=args.tilt, depth=args.depth,
                         duration=args.duration, timeout_s=args.timeout)
    store = SweepStore(args.out)
    try:
        store.start(config, dump_scenario(scenario), provenance(scenario, args.command_line))
    except ValueError as error:
        raise SystemExit(f"tbz-drake: {first_line(error)}") from None
    return _run_sweep(args, store, scenario, config, [])


def _check_executor(args):
    try:
        dask_address(args.executor)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: --executor: {error}") from None


#: What ``sweep --resume`` may be given: how to run the rest, never what to run.
RESUME_OPTIONS = ("--resume", "--workers", "--executor")


def _resume(args):
    given = [a.split("=")[0] for a in args.command_line[2:] if a.startswith("--")]
    extra = [a for a in given if a not in RESUME_OPTIONS]
    if args.scenario is not None or extra:
        raise SystemExit(f"tbz-drake: --resume: {extra[0] if extra else args.scenario} cannot "
                         f"be given with it (the sweep keeps its own); only --workers and "
                         f"--executor can")
    _check_executor(args)
    store = SweepStore(args.resume)
    try:
        config, scenario_yaml, _ = store.load()
        scenario = load_scenario(text=scenario_yaml)
    except (ValueError, OSError) as error:
        raise SystemExit(f"tbz-drake: --resume: {first_line(error)}") from None
    args.out = args.resume
    return _run_sweep(args, store, scenario, config, store.rows())


def _run_sweep(args, store, scenario, config, finished):
    """Run the tasks of ``config`` that ``finished`` lacks, each row appended to ``store`` as it
    lands, then write the tables of every row."""
    start = time.perf_counter()
    try:
        tasks = make_tasks(scenario, config)
    except ValueError as error:
        raise SystemExit(f"tbz-drake: bad sweep: {first_line(error)}") from None
    done = done_keys(finished)
    pending = [t for t in tasks if (t["controller"], t["trial"]) not in done]
    progress = SweepProgress(len(pending))
    stopped = None
    try:
        execute(pending, workers=args.workers, executor=args.executor, progress=progress,
                on_row=lambda k, row: store.append(row))
    except Interrupted as error:
        stopped = error
    except (ImportError, ConnectionError) as error:  # the Dask cluster: before any trial ran
        raise SystemExit(f"tbz-drake: --executor: {first_line(error)} (tbz-drake sweep "
                         f"--resume {store.out} --executor ... runs the sweep later)") from None
    finally:
        progress.finish()
    order = {(t["controller"], t["trial"]): k for k, t in enumerate(tasks)}
    rows = sorted(store.rows(), key=lambda r: order[(r["controller"], int(r["trial"]))])
    if not rows:
        if stopped is not None:
            print(f"tbz-drake: interrupted by {stopped.name} before any run finished",
                  file=sys.stderr)
            return stopped.exit_code
        raise SystemExit("tbz-drake: the sweep has no rows")
    summary = summarize(rows, config.controllers)
    written = write_sweep_outputs(rows, summary, store.out, teacher=scenario.teacher.label)
    if stopped is not None:
        print(f"tbz-drake: interrupted by {stopped.name}; {len(rows)} of {len(tasks)} runs are in "
              f"{store.rows_path} (tbz-drake sweep --resume {store.out} runs the rest)",
              file=sys.stderr)
        return stopped.exit_code
    print(f"{scenario.teacher.label}, {config.runs} trials per controller")
    print(format_table(summary))
    failed = [r for r in rows if r.get("outcome") != "ok"]
    for row in failed[:10]:
        print(f"  failed: {row['controller']} trial {row['trial']}: {row['reason']}")
    resumed = f" ({len(finished)} from before)" if finished else ""
    print(f"{len(rows)} runs{resumed}, {len(pending)} in {time.perf_counter() - start:.1f} s on "
          f"{args.executor or f'{args.workers} local worker(s)'}; wrote into {store.out}/: "
          + ", ".join(p.name for p in [store.manifest_path, store.rows_path, *written]))
    return 0
