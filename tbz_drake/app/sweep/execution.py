"""Running a sweep's tasks: one trial in a process (:func:`run_trial`), and many on local
spawn-started processes or a Dask cluster (:func:`execute`), where a failed, hung or killed run
fails only its own row."""

import concurrent.futures
import multiprocessing
import os
import time
import warnings

import numpy as np

from tbz_drake.app.run import run
from tbz_drake.controllers import controller_variants
from tbz_drake.controllers.base import variant_override
from tbz_drake.geometry import pose_error
from tbz_drake.scenario import load_scenario, merge_scenario
from tbz_drake.scene import true_image_errors


def trial_scenario(task):
    """The scenario a task runs: the sweep's resolved scenario, the trial's draws and the
    controller variant merged over it (one merge path), and the duration override."""
    scenario = load_scenario(text=task["scenario_yaml"])
    scenario = merge_scenario(scenario, task["overrides_yaml"], "the trial", check=False)
    scenario = merge_scenario(scenario,
                              variant_override(controller_variants()[task["controller"]]),
                              f"controller {task['controller']}", check=False)
    if task.get("duration"):
        scenario = merge_scenario(scenario, {"duration": float(task["duration"])},
                                  "--duration", check=False)
    return scenario.check()


def run_trial(task):
    """Run one ``task`` (:func:`~tbz_drake.app.sweep.sampling.make_tasks`) in this process;
    returns a row of :data:`~tbz_drake.app.sweep.summary.COLUMNS`. ``fault`` (``"raise"``,
    ``"crash"``, ``"hang"``) exercises the harness."""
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
        scenario = trial_scenario(task)
        deadline = start + float(task.get("timeout_s", 300.0))

        def monitor(context):
            if time.perf_counter() > deadline:
                raise TimeoutError(f"exceeded {task.get('timeout_s')} s of wall time")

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
    distance, angle = pose_error(np.asarray(results["final"]["X_WC"]),
                                 np.asarray(results["truth"]["X_WC_desired"]))
    settled = np.flatnonzero(rms > 1.0)
    e_v = np.linalg.norm(np.asarray(results["e_v"]), axis=1)
    above = np.flatnonzero(e_v >= 1e-3)
    recorded = results["intervals"].get("waiting_for_desired_image", [[0.0, 0.0]])[0][1]
    t_conv = (float(t[settled[-1] + 1]) - recorded if len(settled) and settled[-1] + 1 < len(t)
              else (0.0 if not len(settled) else float("nan")))
    best = results["truth"]["realizability_residual_px"]
    row.update(
        outcome="ok", converged=bool(results["final"]["converged"]),
        status=results["final"]["status"], reason=results["final"]["reason"],
        beta0=results["truth"]["beta0"], image_error_px=float(rms[-1]), best_px=float(best),
        image_ratio=float(rms[-1]) / best if best > 1e-6 else float("nan"),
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
        from distributed import Client  # the optional 'dask' extra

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


