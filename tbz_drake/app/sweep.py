"""Monte-Carlo sweeps: many runs of a scenario under random calibration errors and starts, for
several controllers, on local processes or a Dask cluster.

    tbz-drake sweep SCENARIO.yaml --runs N --controllers tbz,ibvs,pbvs --workers K --out DIR
                    [--executor dask://HOST:PORT]

Each trial draws, from a generator seeded by ``(seed, trial)``:

* the estimate ``A_hat``: each focal term off by up to ``focal`` (relative), the principal
  point by up to ``principal`` px, the skew angle by up to ``skew`` rad;
* the estimate ``R_EC_hat``: the true ``R_EC`` turned by up to ``rotation`` deg about a random
  axis;
* the start ``q0``: each joint of the scenario's ``q0`` moved by up to ``start`` rad, redrawn
  until the target is in view;
* with ``tilt`` > 0, the target plate tilted by up to ``tilt`` deg about a random horizontal
  axis and turned about the vertical (redrawn until both cameras see it);
* with ``depth`` > 0, the guess ``Z1_star_hat``: the true depth of point 1 at the goal times a
  factor from ``1 - depth`` to ``1 + depth``.

Each trial's goal -- the teach pose, or in teach by zooming the pose that best reproduces the
zoomed image -- is checked with Drake's ``InverseKinematics`` from the start; a trial whose goal
the arm cannot reach is marked ``reachable = False`` and counted apart, not as a controller
failure. The controller ``tbz_paper`` is ``tbz`` with ``refine: none`` (the paper's controller
alone); ``tbz_adaptive`` and ``tbz_paper_adaptive`` are the two with ``depth_estimate:
adaptive`` (the same initial guess, then the online estimate).

Every controller runs on the same trials. Workers build their own diagrams from the scenario
text (Diagrams do not pickle), in ``spawn``-started processes (a forked worker hangs once its
parent has rendered, docs/design.md section 9.7). A run that raises, exceeds its wall-clock limit, or
kills its worker process is recorded as failed with its reason, and the sweep goes on.
"""

import concurrent.futures
import csv
import multiprocessing
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: Columns of ``runs.csv``.
COLUMNS = ("controller", "trial", "outcome", "reachable", "converged", "status", "reason",
           "beta0", "image_error_px", "best_px", "image_ratio", "pose_error_mm",
           "pose_error_deg", "time_to_converge_s", "time_e_v_s", "peak_w_rad_s", "peak_v_m_s",
           "z1_star_hat", "z1_star", "wall_s")

#: Sweep controller names -> scenario overrides.
VARIANTS = {"tbz": {"controller": "tbz"},
            "tbz_paper": {"controller": "tbz", "refine": "none"},
            "ibvs": {"controller": "ibvs"}, "pbvs": {"controller": "pbvs"},
            "hbvs": {"controller": "hbvs"},
            "ibvs_layout": {"controller": "ibvs", "ibvs_depths": "layout"},
            "tbz_adaptive": {"controller": "tbz", "depth_estimate": "adaptive"},
            "tbz_paper_adaptive": {"controller": "tbz", "refine": "none",
                                   "depth_estimate": "adaptive"}}


@dataclass
class SweepConfig:
    """The distribution of a sweep (module docstring)."""

    runs: int = 20
    controllers: tuple = ("tbz", "ibvs", "pbvs")
    """Names of :data:`VARIANTS`."""
    focal: float = 0.2
    principal: float = 20.0
    skew: float = 0.02
    rotation: float = 5.0
    start: float = 0.1
    seed: int = 0
    tilt: float = 0.0
    """Tilt the target plate by up to this [deg] about a random horizontal axis (module
    docstring)."""
    depth: float = 0.0
    """Draw ``Z1_star_hat`` off the true depth by a factor from ``1 - depth`` to
    ``1 + depth`` (module docstring); 0 keeps the scenario's."""
    duration: float = None
    """Overrides the scenario's duration when set [s]."""
    timeout_s: float = 300.0
    """Wall-clock limit of one run."""


def _rpy_deg(R):
    from pydrake.math import RollPitchYaw, RotationMatrix

    return list(np.degrees(RollPitchYaw(RotationMatrix(R)).vector()))


def sample_trial(scenario, config, trial):
    """The scenario overrides (a dict) of trial ``trial``."""
    from pydrake.systems.framework import DiagramBuilder

    from tbz_drake.scene import add_scene, check_geometry, tilted_target
    from tbz_drake.geometry import rotation_from_axis_angle
    from tbz_drake.scenario import Intrinsics

    rng = np.random.default_rng([config.seed, trial])
    A = scenario.A
    A_hat = Intrinsics(A.l1 * (1 + rng.uniform(-config.focal, config.focal)),
                       A.l2 * (1 + rng.uniform(-config.focal, config.focal)),
                       A.u0 + rng.uniform(-config.principal, config.principal),
                       A.v0 + rng.uniform(-config.principal, config.principal),
                       A.phi + rng.uniform(-config.skew, config.skew))
    axis = rng.normal(size=3)
    turn = rotation_from_axis_angle(axis / np.linalg.norm(axis),
                                    np.radians(rng.uniform(0.0, config.rotation)))
    R_EC_hat = scenario.X_EC.matrix()[:3, :3] @ turn
    overrides = {
        "A_hat": {"l1": A_hat.l1, "l2": A_hat.l2, "u0": A_hat.u0, "v0": A_hat.v0,
                  "phi": A_hat.phi},
        "X_EC_hat": {"xyz": list(scenario.X_EC.xyz), "rpy_deg": _rpy_deg(R_EC_hat)},
    }
    for _ in range(100):
        q0 = list(np.asarray(scenario.q0) + rng.uniform(-config.start, config.start, 7))
        if config.tilt > 0:
            X_WT = tilted_target(scenario, rng.uniform(0.0, config.tilt),
                                 rng.uniform(0.0, 360.0), rng.uniform(-180.0, 180.0))
            overrides["X_WT"] = {"xyz": X_WT.xyz, "rpy_deg": X_WT.rpy_deg}
        candidate = _with(scenario, {**overrides, "q0": q0})
        try:
            plant, _, arm = add_scene(DiagramBuilder(), candidate)
            check_geometry(candidate, plant, arm)
        except ValueError:
            continue
        overrides["q0"] = q0
        if config.depth > 0:
            from tbz_drake.scene import desired_depth

            truth = desired_depth(_with(scenario, overrides))
            overrides["Z1_star_hat"] = truth * (1.0 + rng.uniform(-config.depth, config.depth))
        return overrides
    raise ValueError(f"trial {trial}: no start within +-{config.start} rad sees the target")


def _with(scenario, overrides):
    import copy

    from tbz_drake.scenario import Gains, Intrinsics, Pose

    s = copy.deepcopy(scenario)
    for key, value in overrides.items():
        if key == "A_hat":
            s.A_hat = Intrinsics(**value)
        elif key in ("X_EC_hat", "X_WT"):
            setattr(s, key, Pose(**value))
        elif key == "gains":
            s.gains = Gains(**value)
        else:
            setattr(s, key, value)
    return s.check()


def run_trial(task):
    """Run one ``task`` (a dict: ``scenario_yaml``, ``overrides``, ``controller``, ``trial``,
    ``duration``, ``timeout_s``, and optionally ``fault``) in this process; returns a row of
    :data:`COLUMNS`. ``fault`` (``"raise"``, ``"crash"``, ``"hang"``) exercises the harness."""
    import os

    from tbz_drake.app.run import run
    from tbz_drake.scene import true_image_errors
    from tbz_drake.scenario import load_scenario

    start = time.perf_counter()
    row = {"controller": task["controller"], "trial": task["trial"],
           "reachable": task.get("reachable", True)}
    fault = task.get("fault")
    if fault == "crash":
        os._exit(3)
    if fault == "hang":
        time.sleep(3600)
    try:
        if fault == "raise":
            raise RuntimeError("injected failure")
        scenario = _with(load_scenario(text=task["scenario_yaml"]),
                         {**task["overrides"], **VARIANTS[task["controller"]]})
        if task.get("duration"):
            scenario.duration = float(task["duration"])
        scenario.check()
        deadline = start + float(task.get("timeout_s", 300.0))

        def monitor(context):
            if time.perf_counter() > deadline:
                raise TimeoutError(f"exceeded {task.get('timeout_s')} s of wall time")

        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            results = run(scenario=scenario, monitor=monitor)
    except Exception as error:  # noqa: BLE001 - a sweep records any failure and goes on
        row.update(outcome="failed", reason=f"{type(error).__name__}: "
                                            f"{' '.join(str(error).split())[:200]}",
                   wall_s=time.perf_counter() - start)
        return row
    t = np.asarray(results["t"])
    q = np.asarray(results["q"])
    errors = true_image_errors(scenario, q)
    rms = np.sqrt((errors ** 2).mean(axis=1))
    from tbz_drake.geometry import pose_error

    distance, angle = pose_error(np.asarray(results["final"]["X_WC"]),
                                 np.asarray(results["truth"]["X_WC_desired"]))
    settled = np.flatnonzero(rms > 1.0)
    e_v = np.linalg.norm(np.asarray(results["e_v"]), axis=1)
    above = np.flatnonzero(e_v >= 1e-3)
    recorded = results["intervals"].get("waiting_for_desired_image", [[0.0, 0.0]])[0][1]
    t_conv = (float(t[settled[-1] + 1]) - recorded if len(settled) and settled[-1] + 1 < len(t)
              else (0.0 if not len(settled) else float("nan")))
    row.update(
        outcome="ok", converged=bool(results["final"]["converged"]),
        status=results["final"]["status"], reason=results["final"]["reason"],
        beta0=results["truth"]["beta0"], image_error_px=float(rms[-1]),
        best_px=float(results["truth"]["realizability_residual_px"]),
        image_ratio=(float(rms[-1]) / results["truth"]["realizability_residual_px"]
                     if results["truth"]["realizability_residual_px"] > 1e-6 else float("nan")),
        pose_error_mm=1e3 * distance, pose_error_deg=float(np.degrees(angle)),
        time_to_converge_s=t_conv,
        time_e_v_s=(float(t[above[-1] + 1]) - recorded if len(above) and above[-1] + 1 < len(t)
                    else (0.0 if not len(above) else float("nan"))),
        z1_star_hat=float(results["z1_star_hat"][-1]) if "z1_star_hat" in results
        else float(scenario.Z1_star_hat),
        z1_star=float(results["truth"]["Z1_star"]),
        peak_w_rad_s=float(np.linalg.norm(results["w_E"], axis=1).max()),
        peak_v_m_s=float(np.linalg.norm(results["v_E"], axis=1).max()),
        wall_s=time.perf_counter() - start)
    return row


def trial_goal_reachable(scenario):
    """Whether the arm can reach ``scenario``'s goal from its start (module docstring): the
    teach pose in TBS, the least-squares pose for the zoomed image in TBZ."""
    from tbz_drake.scene import desired_camera_pose, goal_reachable

    s = scenario
    if s.mode == "tbs":
        return True  # the arm was at the teach pose
    X_best = desired_camera_pose(s)
    return goal_reachable(s, X_best)[0]


def make_tasks(scenario_yaml, config, faults=None):
    """The tasks of a sweep: every controller on every trial."""
    from tbz_drake.scenario import load_scenario

    scenario = load_scenario(text=scenario_yaml)
    unknown = [c for c in config.controllers if c not in VARIANTS]
    if unknown:
        raise ValueError(f"unknown controller {unknown[0]!r}; choose from "
                         f"{', '.join(VARIANTS)}")
    tasks = []
    for trial in range(config.runs):
        overrides = sample_trial(scenario, config, trial)
        reachable = trial_goal_reachable(_with(scenario, overrides))
        for controller in config.controllers:
            task = {"scenario_yaml": scenario_yaml, "overrides": overrides,
                    "controller": controller, "trial": trial, "duration": config.duration,
                    "timeout_s": config.timeout_s, "reachable": reachable}
            if faults and (controller, trial) in faults:
                task["fault"] = faults[(controller, trial)]
            tasks.append(task)
    return tasks


def _local_executor(workers):
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"))


def _failed(task, reason):
    return {"controller": task["controller"], "trial": task["trial"], "outcome": "failed",
            "reason": reason}


def _report(progress, rows):
    if progress:
        done = [r for r in rows if r is not None]
        progress(len(done), len(rows), sum(r.get("outcome") != "ok" for r in done))


def execute(tasks, workers=1, executor=None, progress=None):
    """Run ``tasks``; returns rows in task order.

    ``executor`` ``None`` runs a local ``ProcessPoolExecutor`` (spawn); ``"dask://HOST:PORT"``
    submits to that Dask scheduler's ``concurrent.futures`` executor. A worker that dies
    fails only the task it held (the pool is restarted for the rest); a task past its
    ``timeout_s`` (plus a margin) is recorded as hung. ``progress(done, total, failed)`` is
    called after each run (e.g. :class:`tbz_drake.app.progress.SweepProgress`).
    """
    rows = [None] * len(tasks)
    if executor is not None and str(executor).startswith("dask://"):
        from distributed import Client

        with Client(str(executor)[len("dask://"):]) as client:
            pool = client.get_executor(pure=False)
            futures = {pool.submit(run_trial, task): k for k, task in enumerate(tasks)}
            for future in concurrent.futures.as_completed(futures):
                k = futures[future]
                try:
                    rows[k] = future.result()
                except Exception as error:  # noqa: BLE001 - a lost worker fails one task
                    rows[k] = _failed(tasks[k], f"worker lost: {type(error).__name__}")
                _report(progress, rows)
        return rows
    if executor is not None:
        raise ValueError(f"executor must be empty or dask://HOST:PORT, got {executor!r}")
    _run_local(tasks, rows, list(range(len(tasks))), workers, progress)
    return rows


def _run_local(tasks, rows, pending, workers, progress):
    """Fill ``rows[k]`` for ``k`` in ``pending`` on local spawn-started processes.

    When a worker dies or hangs the pool is torn down. The tasks that were in flight with it
    are suspects: they run again one at a time, so the one that kills its worker is the only
    one recorded as failed."""
    suspects = []
    pool = _local_executor(workers)
    futures = {}
    queue = list(pending)
    broken = False
    try:
        while queue or futures:
            while queue and len(futures) < workers:
                k = queue.pop(0)
                futures[pool.submit(run_trial, tasks[k])] = (k, time.perf_counter())
            done, _ = concurrent.futures.wait(futures, timeout=1.0,
                                              return_when=concurrent.futures.FIRST_COMPLETED)
            for future in done:
                k, _ = futures.pop(future)
                try:
                    rows[k] = future.result()
                except concurrent.futures.process.BrokenProcessPool:
                    suspects.append(k)
                    broken = True
                if rows[k] is not None:
                    _report(progress, rows)
            now = time.perf_counter()
            for future, (k, started) in list(futures.items()):
                limit = float(tasks[k].get("timeout_s", 300.0))
                if now - started > limit + 5.0 + 0.1 * limit:  # its own monitor had time
                    if workers == 1:
                        rows[k] = _failed(tasks[k], "hung: no result within its time limit")
                    else:
                        suspects.append(k)
                    futures.pop(future)
                    broken = True
            if broken:
                suspects += [k for k, _ in futures.values()]
                queue = [k for k in queue if k not in suspects]
                break
    finally:
        if broken:
            processes = getattr(pool, "_processes", None) or {}  # a hung worker must go
            for process in list(processes.values()):
                process.terminate()
        pool.shutdown(wait=not broken, cancel_futures=True)
    if not broken:
        return
    for k in dict.fromkeys(suspects):  # one at a time: a crash now is this task's own
        if rows[k] is not None:
            continue
        if workers == 1:
            rows[k] = _failed(tasks[k], "worker process died")
            continue
        _run_local(tasks, rows, [k], 1, progress)
    rest = [k for k in pending if rows[k] is None]
    if rest:
        _run_local(tasks, rows, rest, workers, progress)


def summarize(rows, controllers):
    """Per-controller statistics (a list of dicts)."""
    out = []
    for controller in controllers:
        mine = [r for r in rows if r["controller"] == controller]
        unreachable = [r for r in mine if not r.get("reachable", True)]
        mine = [r for r in mine if r.get("reachable", True)]
        ok = [r for r in mine if r.get("outcome") == "ok"]
        conv = [r for r in ok if r["converged"]]
        positive = [r for r in ok if r["beta0"] > 0]

        def stat(key, rows_=ok, q=50):
            values = [r[key] for r in rows_ if np.isfinite(r.get(key, np.nan))]
            return float(np.percentile(values, q)) if values else float("nan")

        out.append({
            "controller": controller, "runs": len(mine), "unreachable": len(unreachable),
            "failed": len(mine) - len(ok),
            "converged": len(conv) / max(len(mine), 1),
            "converged_beta0_positive": (sum(r["converged"] for r in positive)
                                         / max(len(positive), 1)),
            "beta0_positive_runs": len(positive),
            "image_error_median": stat("image_error_px"),
            "image_error_p95": stat("image_error_px", q=95),
            "image_ratio_median": stat("image_ratio"),
            "image_ratio_p95": stat("image_ratio", q=95),
            "pose_error_mm_median": stat("pose_error_mm"),
            "pose_error_mm_p95": stat("pose_error_mm", q=95),
            "time_to_converge_median": stat("time_to_converge_s", conv),
            "time_e_v_median": stat("time_e_v_s", conv),
            "depth_error_median": stat("depth_error", [
                {"depth_error": abs(r["z1_star_hat"] / r["z1_star"] - 1.0)} for r in ok
                if r.get("z1_star_hat") and r.get("z1_star")]),
            "peak_v_median": stat("peak_v_m_s"), "peak_w_median": stat("peak_w_rad_s"),
        })
    return out


def format_table(summary):
    header = (f"{'controller':<19}{'runs':>5}{'unreach':>8}{'failed':>7}{'converged':>10}"
              f"{'(beta0>0)':>10}{'image px med':>13}{'p95':>8}{'x best med':>11}{'p95':>7}"
              f"{'pose mm med':>12}{'p95':>7}{'t_conv s':>9}{'t_ev s':>7}{'peak v':>7}{'peak w':>7}"
              f"{'Z1* err':>8}")
    lines = [header]
    for s in summary:
        lines.append(
            f"{s['controller']:<19}{s['runs']:>5}{s['unreachable']:>8}{s['failed']:>7}"
            f"{s['converged']:>10.1%}"
            f"{s['converged_beta0_positive']:>10.1%}{s['image_error_median']:>13.3f}"
            f"{s['image_error_p95']:>8.2f}{s['image_ratio_median']:>11.3f}"
            f"{s['image_ratio_p95']:>7.2f}{s['pose_error_mm_median']:>12.2f}"
            f"{s['pose_error_mm_p95']:>7.1f}{s['time_to_converge_median']:>9.2f}"
            f"{s['time_e_v_median']:>7.2f}{s['peak_v_median']:>7.3f}{s['peak_w_median']:>7.3f}"
            f"{s['depth_error_median']:>8.1%}")
    return "\n".join(lines)


def write_outputs(rows, summary, out):
    """``runs.csv``, ``summary.csv`` and two plots in ``out``; returns the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "runs.csv", out / "summary.csv"]
    with open(paths[0], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        for row in rows:
            writer.writerow({key: row.get(key, "") for key in COLUMNS})
    with open(paths[1], "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(summary[0]))
        writer.writeheader()
        writer.writerows(summary)
    from tbz_drake.app.figures import plt

    controllers = [s["controller"] for s in summary]
    ok = [r for r in rows if r.get("outcome") == "ok"]
    fig, ax = plt.subplots(figsize=(6, 4))
    data = [[max(r["image_error_px"], 1e-6) for r in ok if r["controller"] == c]
            for c in controllers]
    ax.boxplot(data, tick_labels=controllers)
    ax.set_yscale("log")
    ax.set_ylabel("final image error RMS [px]")
    ax.set_title("Final image error per controller")
    fig.tight_layout()
    fig.savefig(out / "image_error.png", dpi=110)
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(6, 4))
    for k, c in enumerate(controllers):
        mine = [r for r in ok if r["controller"] == c]
        ax.scatter([r["beta0"] for r in mine],
                   [k + (0.15 if r["converged"] else -0.15) for r in mine], s=10,
                   c=["tab:green" if r["converged"] else "tab:red" for r in mine])
    ax.set_yticks(range(len(controllers)), controllers)
    ax.set_xlabel("beta0 (eq. 48)")
    ax.set_title("Converged (green, upper) or not (red, lower) against beta0")
    fig.tight_layout()
    fig.savefig(out / "beta0_vs_success.png", dpi=110)
    plt.close(fig)
    return paths + [out / "image_error.png", out / "beta0_vs_success.png"]
