"""Monte-Carlo sweeps: the sampling, local and Dask execution, and runs that fail, crash or
hang without stopping the others."""

import csv

import numpy as np
import pytest

from tbz_drake.app.cli import main
from tbz_drake.app.sweep.execution import execute, trial_scenario
from tbz_drake.app.sweep.sampling import (
    SweepConfig,
    make_tasks,
    sample_trial,
    trial_goal_reachable,
)
from tbz_drake.app.sweep.summary import summarize
from tbz_drake.config import Pose
from tbz_drake.geometry import rotation_angle
from tbz_drake.scenario import load_scenario, merge_scenario
from tbz_drake.scene import desired_depth

TBS = "teacher: !Showing {}\nduration: 3.0\n"


def test_trials_are_seeded_and_stay_inside_their_bounds():
    s = load_scenario(text=TBS)
    config = SweepConfig(focal=0.2, principal=20.0, skew=0.02, rotation=5.0, start=0.1, seed=3)
    for trial in range(5):
        o = sample_trial(s, config, trial)
        assert o == sample_trial(s, config, trial)  # reproducible
        assert abs(o["A_hat"]["l1"] / s.A.l1 - 1) <= 0.2
        assert abs(o["A_hat"]["u0"] - s.A.u0) <= 20.0
        assert abs(o["A_hat"]["phi"] - s.A.phi) <= 0.02
        assert np.all(np.abs(np.asarray(o["arm"]["q0"]) - s.arm.q0) <= 0.1)
        R_hat = Pose(**o["X_EC_hat"]).matrix()[:3, :3]
        assert np.degrees(rotation_angle(s.X_EC.matrix()[:3, :3].T @ R_hat)) <= 5.0 + 1e-9
    assert sample_trial(s, config, 0) != sample_trial(s, config, 1)


@pytest.mark.slow  # 20-45 s: worker processes and their timeouts
def test_failed_crashed_and_hung_runs_are_recorded_and_the_rest_go_on():
    config = SweepConfig(runs=2, controllers=("tbz", "ibvs"), timeout_s=5.0)
    faults = {("tbz", 0): "crash", ("ibvs", 0): "hang", ("tbz", 1): "raise"}
    tasks = make_tasks(load_scenario(text=TBS), config, faults)
    rows = execute(tasks, workers=2)
    by = {(r["controller"], r["trial"]): r for r in rows}
    assert by[("tbz", 0)]["reason"] == "worker process died (2 times)"  # tried once more
    assert by[("ibvs", 0)]["reason"].startswith("hung")
    assert by[("tbz", 1)]["reason"] == "RuntimeError: injected failure"
    assert all(by[k]["outcome"] == "failed" for k in faults)
    assert by[("ibvs", 1)]["outcome"] == "ok"
    summary = {s["controller"]: s for s in summarize(rows, config.controllers)}
    assert summary["tbz"]["failed"] == 2 and summary["ibvs"]["failed"] == 1


def killing(tasks, tmp_path):
    """``tasks`` with the first trial's worker killed (SIGKILL) mid-trial the first time, and
    the second trial's every time."""
    tasks = [dict(t) for t in tasks]
    tasks[0].update(fault="kill_once", marker=str(tmp_path / "killed_once"))
    tasks[1].update(fault="kill")
    return tasks


def test_a_worker_killed_mid_trial_on_the_local_pool_is_retried_once():
    import tempfile
    from pathlib import Path

    config = SweepConfig(runs=3, controllers=("tbz",), duration=2.0)
    with tempfile.TemporaryDirectory() as tmp:
        tasks = killing(make_tasks(load_scenario(text=TBS), config), Path(tmp))
        rows = execute(tasks, workers=2)
    assert rows[0]["outcome"] == "ok"  # killed once, then it ran
    assert rows[1]["outcome"] == "failed"
    assert rows[1]["reason"] == "worker process died (2 times)"
    assert rows[2]["outcome"] == "ok"  # in flight beside a killed one, it still ran


@pytest.mark.slow  # 20-45 s: worker processes and their timeouts
def test_a_small_sweep_on_a_dask_local_cluster_survives_a_killed_worker(tmp_path):
    """The worker's nanny starts it again after each kill, as a ``dask worker`` process does.
    A LocalCluster also drops a nanny whose worker is still gone after its
    ``lost-worker-timeout`` (15 s); on a loaded machine a worker that is killed on every start
    can be down at that instant, and the cluster is left with none (measured: 9 of 11 runs
    with both cores busy). The timeout is lifted here so that the nanny alone decides."""
    distributed = pytest.importorskip("distributed")
    import dask

    with dask.config.set({"distributed.deploy.lost-worker-timeout": "1h"}), \
            distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                     host="127.0.0.1", dashboard_address=None) as cluster:
        config = SweepConfig(runs=3, controllers=("tbz",), duration=2.0, timeout_s=60.0)
        tasks = killing(make_tasks(load_scenario(text=TBS), config), tmp_path)
        rows = execute(tasks, executor=f"dask://{cluster.scheduler_address}")
    assert [r["outcome"] for r in rows] == ["ok", "failed", "ok"]
    assert rows[1]["reason"].startswith("worker lost 2 times")
    assert all(r["image_error_px"] < 50.0 for r in rows if r["outcome"] == "ok")


@pytest.mark.slow  # 20-45 s: worker processes and their timeouts
def test_a_dask_cluster_that_returns_nothing_fails_the_rows_in_bounded_time():
    """A scheduler with no workers never runs a task; each row is recorded as hung after its
    time limit (here 2 s of trial plus the margin), first with the others, then alone."""
    import time

    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        config = SweepConfig(runs=2, controllers=("tbz",), duration=1.0, timeout_s=2.0)
        start = time.perf_counter()
        rows = execute(make_tasks(load_scenario(text=TBS), config),
                       executor=f"dask://{cluster.scheduler_address}")
        elapsed = time.perf_counter() - start
    assert [r["outcome"] for r in rows] == ["failed", "failed"]
    assert all(r["reason"] == "hung: no result from the Dask cluster within 7 s "
                              "(it has no workers)" for r in rows), rows
    assert elapsed < 3 * (7.2 + 1.0) + 20.0  # once together, once each alone; not 300 s


@pytest.mark.slow  # 20-45 s: worker processes and their timeouts
def test_an_interrupted_sweep_keeps_every_finished_row_and_resume_completes_it(tmp_path):
    import signal as signals
    import subprocess
    import sys
    import time

    scenario = tmp_path / "s.yaml"
    scenario.write_text(TBS)
    args = [str(scenario), "--runs", "8", "--controllers", "tbz", "--workers", "2",
            "--duration", "2"]
    whole, part = tmp_path / "whole", tmp_path / "part"
    assert main(["sweep", *args, "--out", str(whole)]) == 0
    process = subprocess.Popen([sys.executable, "-m", "tbz_drake.app.cli", "sweep", *args,
                                "--out", str(part)], stdout=subprocess.DEVNULL,
                               stderr=subprocess.PIPE, text=True)
    rows = part / "rows.jsonl"
    deadline = time.time() + 120
    while time.time() < deadline and process.poll() is None:
        if rows.exists() and len(rows.read_text().splitlines()) >= 4:  # about half
            break
        time.sleep(0.1)
    process.send_signal(signals.SIGINT)
    _, err = process.communicate(timeout=120)
    assert process.returncode == 130
    lines = [line for line in err.splitlines() if not line.strip().startswith("runs ")]
    assert len(lines) == 1 and "interrupted by SIGINT" in lines[0], lines
    kept = len(rows.read_text().splitlines())
    assert 4 <= kept < 8
    assert main(["sweep", "--resume", str(part), "--workers", "2"]) == 0
    assert (part / "summary.csv").read_text() == (whole / "summary.csv").read_text()

    def without_wall(path):
        with open(path) as f:
            return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(f)]

    assert without_wall(part / "runs.csv") == without_wall(whole / "runs.csv")
    assert main(["sweep", *args, "--out", str(whole)]) == 2  # the folder holds a sweep


def test_a_sweep_folder_records_what_it_ran(tmp_path):
    import json

    scenario = tmp_path / "s.yaml"
    scenario.write_text(TBS)
    out = tmp_path / "out"
    assert main(["sweep", str(scenario), "--runs", "1", "--controllers", "tbz", "--workers",
                 "1", "--duration", "1", "--seed", "5", "--out", str(out)]) == 0
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["config"]["seed"] == 5 and manifest["config"]["controllers"] == ["tbz"]
    assert load_scenario(text=manifest["scenario_yaml"]) == load_scenario(text=TBS)
    assert manifest["provenance"]["command"][:2] == ["tbz-drake", "sweep"]
    assert manifest["provenance"]["drake"]


def test_the_sweep_cli_writes_its_table_csv_and_plots(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(TBS)
    out = tmp_path / "out"
    assert main(["sweep", str(scenario), "--runs", "2", "--controllers", "tbz,pbvs",
                 "--workers", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "converged" in printed and "pbvs" in printed
    with open(out / "runs.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4 and {r["controller"] for r in rows} == {"tbz", "pbvs"}
    for row in rows:  # what the mapper's comparison counts: lost features, limit margins
        assert float(row["features_lost_s"]) == 0.0 and 0.0 < float(row["limit_margin_rad"]) < 3
        assert int(row["mapper_position_frames"]) >= 0
    for name in ("summary.csv", "image_error.png", "beta0_vs_success.png"):
        assert (out / name).stat().st_size > 0
    assert "teach by showing, 2 trials per controller" in printed
    from PIL import Image

    for name in ("image_error.png", "beta0_vs_success.png"):
        with Image.open(out / name) as image:
            assert "(teach by showing)" in image.text["Title"], name
    assert main(["sweep", str(scenario), "--controllers", "tbz,lqr"]) == 2
    assert "unknown controller 'lqr'" in capsys.readouterr().err


def test_tilted_trials_stay_inside_their_bound_and_have_a_reachability_check():
    s = load_scenario(text="duration: 2.0\n")
    config = SweepConfig(tilt=35.0, seed=1)
    normal_0 = s.X_WT.matrix()[:3, 2]
    for trial in range(4):
        o = sample_trial(s, config, trial)
        assert o == sample_trial(s, config, trial)
        normal = Pose(**o["X_WT"]).matrix()[:3, 2]
        assert np.degrees(np.arccos(np.clip(normal @ normal_0, -1, 1))) <= 35.0 + 1e-6
        assert trial_goal_reachable(merge_scenario(s, o)) is True  # these stay in reach
    # A goal far beyond the arm is reported unreachable, not as a controller failure.
    far = merge_scenario(s, "{X_WT: {xyz: [1.6, 0.0, 0.0]}, "
                            "teacher: {X_WF: {xyz: [1.6, 0.0, 1.2]}}}")
    assert trial_goal_reachable(far) is False


def test_unreachable_trials_are_counted_apart():
    ok = {"outcome": "ok", "converged": True, "beta0": 1.0, "image_error_px": 0.5,
          "best_px": 0.5, "image_ratio": 1.0, "pose_error_mm": 0.0, "time_to_converge_s": 1.0,
          "peak_v_m_s": 0.1, "peak_w_rad_s": 0.1}
    rows = [{**ok, "controller": "tbz", "trial": 0, "reachable": True},
            {**ok, "controller": "tbz", "trial": 1, "reachable": False, "converged": False}]
    (summary,) = summarize(rows, ("tbz",))
    assert summary["unreachable"] == 1 and summary["runs"] == 1
    assert summary["converged"] == 1.0


def test_the_sweep_cli_refuses_a_bad_tilt(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(TBS)
    assert main(["sweep", str(scenario), "--tilt", "95"]) == 2
    assert "--tilt: must be from 0 to 90 deg" in capsys.readouterr().err


@pytest.mark.parametrize("executor", ["tcp://127.0.0.1:8786", "dask://127.0.0.1", "dask://:8786"])
def test_the_sweep_cli_refuses_an_executor_that_is_not_a_dask_address(tmp_path, capsys,
                                                                      executor):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(TBS)
    out = tmp_path / "out"
    assert main(["sweep", str(scenario), "--executor", executor, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"tbz-drake: --executor: executor must be empty or dask://HOST:PORT, "
                   f"got {executor!r}")
    assert not out.exists()  # refused before the sweep's folder is made


def test_a_dask_scheduler_that_cannot_be_reached_is_one_line_and_the_sweep_can_resume(
        tmp_path, capsys):
    pytest.importorskip("distributed")
    import socket

    import dask

    scenario = tmp_path / "s.yaml"
    scenario.write_text(TBS)
    out = tmp_path / "out"
    with socket.socket() as closed:  # a port that nothing listens on
        closed.bind(("127.0.0.1", 0))
        port = closed.getsockname()[1]
    with dask.config.set({"distributed.comm.timeouts.connect": "2s"}):
        code = main(["sweep", str(scenario), "--runs", "1", "--controllers", "tbz",
                     "--executor", f"dask://127.0.0.1:{port}", "--out", str(out)])
    assert code == 2
    (line,) = [x for x in capsys.readouterr().err.splitlines() if x.startswith("tbz-drake")]
    assert line.startswith(f"tbz-drake: --executor: cannot reach the Dask scheduler at "
                           f"127.0.0.1:{port}: ")
    assert line.endswith(f"(tbz-drake sweep --resume {out} --executor ... runs the sweep later)")
    assert (out / "sweep.json").exists()


def test_depth_trials_draw_the_guess_around_the_true_depth():
    s = load_scenario(text=TBS)
    config = SweepConfig(depth=0.5, seed=2)
    guesses = []
    for trial in range(6):
        o = sample_trial(s, config, trial)
        truth = desired_depth(merge_scenario(s, o))
        assert 0.5 * truth <= o["Z1_star_hat"] <= 1.5 * truth
        guesses.append(o["Z1_star_hat"] / truth)
    assert max(guesses) - min(guesses) > 0.2  # drawn, not one value
    assert "Z1_star_hat" not in sample_trial(s, SweepConfig(seed=2), 0)


def test_a_depth_sweep_compares_fixed_and_adaptive_on_the_same_trials(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text("teacher: !Showing {}\nduration: 5.0\n")
    out = tmp_path / "out"
    assert main(["sweep", str(scenario), "--runs", "1", "--controllers",
                 "tbz_paper,tbz_paper_adaptive", "--depth", "0.5", "--workers", "2",
                 "--out", str(out)]) == 0
    with open(out / "runs.csv") as f:
        rows = {r["controller"]: r for r in csv.DictReader(f)}
    fixed, adaptive = rows["tbz_paper"], rows["tbz_paper_adaptive"]
    truth = float(fixed["z1_star"])
    assert float(adaptive["z1_star"]) == pytest.approx(truth)
    assert abs(float(adaptive["z1_star_hat"]) / truth - 1.0) < 0.05
    assert "Z1* err" in capsys.readouterr().out
    assert main(["sweep", str(scenario), "--depth", "1.5"]) == 2
    assert "--depth: must be from 0 to below 1" in capsys.readouterr().err


def test_run_and_sweep_resolve_the_same_scenario_from_a_file_and_an_override(tmp_path):
    """One deep merge: the sweep's trials start from exactly what ``tbz-drake run`` reads, nested
    overrides included, and a trial's draws and controller merge over it the same way."""
    path = tmp_path / "s.yaml"
    path.write_text("A_hat: {l1: 800, l2: 800}\ncontroller: !Tbz {gains: {k_n0: 2.0}}\n"
                    "teacher: !Showing {}\nduration: 2.0\n")
    text = "{A_hat: {l1: 900}, controller: {refine: !NoRefine {}}}"
    resolved = load_scenario(path, text)
    assert (resolved.A_hat.l1, resolved.A_hat.l2) == (900.0, 800.0)
    config = SweepConfig(runs=1, controllers=("tbz", "ibvs"))
    tasks = make_tasks(resolved, config)
    tbz, ibvs = (trial_scenario(task) for task in tasks)
    draws = merge_scenario(resolved, sample_trial(resolved, config, 0))
    # The trial changes only what it draws; the variant only the controller.
    assert tbz == draws
    assert tbz.controller.gains.k_n0 == 2.0  # the file's gain, kept by the "tbz" variant
    assert type(ibvs.controller).__name__ == "Ibvs"
    assert ibvs.A_hat == tbz.A_hat and ibvs.arm == tbz.arm
    # The CLI's sweep gets the same: its tasks carry the same resolved scenario.
    import argparse

    from tbz_drake.app.commands import load_args

    args = argparse.Namespace(scenario=str(path), scenario_text=text, camera=None)
    assert load_args(args) == resolved
    assert load_scenario(text=tasks[0]["scenario_yaml"]) == resolved


def test_resume_refuses_a_setting_or_a_scenario_and_an_empty_folder(tmp_path, capsys):
    scenario = tmp_path / "s.yaml"
    scenario.write_text(TBS)
    for args, named in ((["--runs", "3"], "--runs cannot be given with it"),
                        ([str(scenario)], "s.yaml cannot be given with it"),
                        (["--workers", "1"], "holds no sweep to resume")):
        assert main(["sweep", "--resume", str(tmp_path), *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and named in err[0], err


def test_the_table_prints_a_dash_where_a_value_does_not_exist_and_says_why():
    from tbz_drake.app.sweep.summary import TABLE_COLUMNS, format_table, markdown_table

    nan = float("nan")
    row = {key: 0.5 for _, key, _, _ in TABLE_COLUMNS}
    row.update(controller="ibvs_layout", runs=3, unreachable=0, failed=0,
               image_ratio_median=nan, image_ratio_p95=nan, time_e_v_median=nan)
    text = format_table([row, dict(row, controller="tbz", time_e_v_median=2.5)])
    lines = text.splitlines()
    assert "nan" not in text and lines[1].split()[8:10] == ["-", "-"]
    assert lines[2].split()[13] == "2.50" and lines[1].split()[13] == "-"
    assert lines[3].startswith("  x best -: no best") and lines[4].startswith("  t_ev -:")
    assert len(lines) == 5
    assert format_table([dict(row, image_ratio_median=1.0, image_ratio_p95=1.0,
                              time_e_v_median=1.0)]).count("\n") == 1  # no legend
    table = markdown_table([row])
    assert table.splitlines()[2].count("| - |") >= 1 and "nan" not in table
