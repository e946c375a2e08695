"""Running a sweep's tasks: one trial in a process (:func:`run_trial`), and many on local
spawn-started processes or a Dask cluster (:func:`execute`), where a failed, hung or killed run
fails only its own row."""

import concurrent.futures
import multiprocessing
import os
import signal
import sys
import time
import warnings

import numpy as np

from tbz_drake.controllers import controller_variants
from tbz_drake.controllers.base import variant_override
from tbz_drake.geometry import pose_error
from tbz_drake.scenario import load_scenario, merge_scenario
from tbz_drake.scene import true_image_errors
from tbz_drake.simulation import simulate


def limit_margin(scenario, q):
    """The closest any joint came to a position limit over the run [rad] (negative: past it;
    infinite for an arm without limits)."""
    kinematics = scenario.arm.kinematics()
    lower, upper = kinematics.lower, kinematics.upper
    q = np.asarray(q, dtype=float)
    return float(np.minimum(q - lower, upper - q).min())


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
    returns a row of :data:`~tbz_drake.app.sweep.summary.COLUMNS`. ``fault`` exercises the
    harness: ``"raise"``, ``"crash"`` (the process exits), ``"hang"``, ``"kill"`` (SIGKILL of
    its own process) and ``"kill_once"`` (SIGKILL the first time, when the file ``marker`` does
    not exist yet)."""
    start = time.perf_counter()
    row = {"controller": task["controller"], "trial": task["trial"],
           "reachable": task.get("reachable", True)}
    fault = task.get("fault")
    if fault == "crash":
        os._exit(3)
    if fault == "kill" or (fault == "kill_once" and not os.path.exists(task["marker"])):
        if fault == "kill_once":
            open(task["marker"], "w").close()
        os.kill(os.getpid(), signal.SIGKILL)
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
            results = simulate(scenario, monitor=monitor)
    except Exception as error:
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
        features_lost_s=float(sum(b - a for a, b in results["intervals"].get("features_lost",
                                                                              []))),
        limit_margin_rad=limit_margin(scenario, q),
        mapper_position_frames=int(results["mapper_bound_frames"]["position"]),
        wall_s=time.perf_counter() - start)
    return row


def _ignore_interrupts():
    """A worker leaves Ctrl-C to the sweep's own process, which stops the sweep in order."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _local_executor(workers):
    return concurrent.futures.ProcessPoolExecutor(
        max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
        initializer=_ignore_interrupts)


def _failed(task, reason):
    return {"controller": task["controller"], "trial": task["trial"], "outcome": "failed",
            "reason": reason}


class _Landing:
    """Where finished rows go: into ``rows``, to ``on_row`` (the sweep's store) and to the
    progress display."""

    def __init__(self, rows, progress, on_row):
        self.rows, self.progress, self.on_row = rows, progress, on_row

    def __call__(self, k, row):
        self.rows[k] = row
        if self.on_row is not None:
            self.on_row(k, row)
        if self.progress:
            done = [r for r in self.rows if r is not None]
            self.progress(len(done), len(self.rows),
                          sum(r.get("outcome") != "ok" for r in done))


#: A trial whose worker dies (killed, out of memory) runs once more, then is recorded failed.
ATTEMPTS = 2


def execute(tasks, workers=1, executor=None, progress=None, on_row=None):
    """Run ``tasks``; returns rows in task order.

    ``executor`` ``None`` runs a local ``ProcessPoolExecutor`` (spawn); ``"dask://HOST:PORT"``
    submits to that Dask scheduler's ``concurrent.futures`` executor. A trial whose worker dies
    runs once more, alone, and is recorded as failed with the reason if it dies again; a task
    past its ``timeout_s`` (plus a margin) is recorded as hung. ``on_row(k, row)`` is called
    as each row lands (the sweep's store appends it), and ``progress(done, total, failed)``
    after it (e.g. :class:`tbz_drake.app.progress.SweepProgress`).
    """
    address = dask_address(executor)
    rows = [None] * len(tasks)
    land = _Landing(rows, progress, on_row)
    if address is not None:
        _run_dask(tasks, address, land)
        return rows
    _run_local(tasks, list(range(len(tasks))), workers, land, {})
    return rows


def dask_address(executor):
    """The scheduler's ``HOST:PORT`` of ``executor`` ``"dask://HOST:PORT"``, or ``None`` for
    the local pool (``executor`` empty); a ``ValueError`` names anything else."""
    if not executor:
        return None
    text = str(executor)
    host, _, port = text[len("dask://"):].rpartition(":")
    if not text.startswith("dask://") or not host or not port.isdigit():
        raise ValueError(f"executor must be empty or dask://HOST:PORT, got {executor!r}")
    return text[len("dask://"):]


def _time_limit(task):
    """How long a trial may go without a result before it counts as hung: its own
    ``timeout_s`` (its monitor stops it there) plus a margin for starting a worker."""
    limit = float(task.get("timeout_s", 300.0))
    return limit + 5.0 + 0.1 * limit


def _run_dask(tasks, address, land):
    """All ``tasks`` on the scheduler at once; then each that was lost, once more and alone.

    A worker that dies takes with it the finished results it had not yet sent, so a killed
    worker can fail its neighbours too (Dask recomputes them, and gives up after its
    ``allowed-failures``). Run again one at a time, only the task that kills its worker fails
    again. Nothing waits forever: when no result comes for a trial's time limit
    (:func:`_time_limit`), the tasks still out count as lost (the scheduler can lose track of a
    result whose worker died as it was being fetched, and a cluster can have no workers)."""
    try:
        from distributed import Client  # the optional 'dask' extra
    except ImportError:
        raise ImportError("a dask:// executor needs the 'dask' extra: "
                          "pip install 'tbz-drake[dask]'") from None
    try:
        client = Client(address)
    except OSError as error:
        raise ConnectionError(f"cannot reach the Dask scheduler at {address}: "
                              f"{str(error).splitlines()[0]}") from None
    with client:
        pool = client.get_executor(pure=False)
        lost = _gather_dask(client, pool, tasks, range(len(tasks)), land)
        for k in sorted(lost):
            again = _gather_dask(client, pool, tasks, [k], land)
            if k in again:
                reason = again[k]
                land(k, _failed(tasks[k], reason if reason.startswith("hung")
                                else f"worker lost {ATTEMPTS} times: {reason}"))


def _gather_dask(client, pool, tasks, keys, land):
    """Submit ``keys`` of ``tasks`` to ``pool`` and land each result as it comes; returns
    ``{k: reason}`` of those lost (an error from Dask, or no result within the time limit)."""
    futures = {pool.submit(run_trial, tasks[k]): k for k in keys}
    limit = max(_time_limit(tasks[k]) for k in keys)
    lost = {}
    last = time.perf_counter()
    while futures:
        done, _ = concurrent.futures.wait(futures, timeout=1.0,
                                          return_when=concurrent.futures.FIRST_COMPLETED)
        for future in done:
            k = futures.pop(future)
            last = time.perf_counter()
            try:
                land(k, future.result())
            except Exception as error:
                lost[k] = type(error).__name__
        if futures and time.perf_counter() - last > limit:
            workers = client.scheduler_info().get("workers", {})
            reason = (f"hung: no result from the Dask cluster within {limit:.0f} s"
                      + ("" if workers else " (it has no workers)"))
            for future, k in futures.items():
                future.cancel()
                lost[k] = reason
            break
    return lost


def _run_local(tasks, pending, workers, land, deaths):
    """Fill the rows of ``pending`` on local spawn-started processes.

    When a worker dies or hangs the pool is torn down. The tasks that were in flight with it
    are suspects: they run again one at a time, so a death counts against the task that was
    alone with it (``deaths``), which runs once more and is then recorded as failed."""
    rows = land.rows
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
                    land(k, future.result())
                except concurrent.futures.process.BrokenProcessPool:
                    suspects.append(k)
                    broken = True
            now = time.perf_counter()
            for future, (k, started) in list(futures.items()):
                if now - started > _time_limit(tasks[k]):  # its own monitor had time
                    if workers == 1:
                        land(k, _failed(tasks[k], "hung: no result within its time limit"))
                    else:
                        suspects.append(k)
                    futures.pop(future)
                    broken = True
            if broken:
                suspects += [k for k, _ in futures.values()]
                queue = [k for k in queue if k not in suspects]
                break
    finally:
        stop = broken or sys.exc_info()[0] is not None  # a dead or hung worker, or interrupted
        if stop:
            processes = getattr(pool, "_processes", None) or {}
            for process in list(processes.values()):
                process.terminate()
        pool.shutdown(wait=not stop, cancel_futures=True)
    if not broken:
        return
    for k in dict.fromkeys(suspects):  # one at a time: a death now is this task's own
        if rows[k] is not None:
            continue
        if workers == 1:
            deaths[k] = deaths.get(k, 0) + 1
            if deaths[k] >= ATTEMPTS:
                land(k, _failed(tasks[k], f"worker process died ({deaths[k]} times)"))
                continue
        _run_local(tasks, [k], 1, land, deaths)
    rest = [k for k in pending if rows[k] is None]
    if rest:
        _run_local(tasks, rest, workers, land, deaths)
