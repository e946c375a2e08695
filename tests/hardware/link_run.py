"""Run a station and a controller as two processes on one LCM bus, and report what happened
as one JSON line. Run inside a network namespace of its own (test_two_processes.py does):

    python link_run.py SCENARIO OUT [--drop F] [--kill_after S] [--scenario_text YAML]
"""

import argparse
import json
import signal
import subprocess
import sys
import time

CLI = [sys.executable, "-m", "tbz_drake.app.cli"]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("scenario")
    parser.add_argument("out")
    parser.add_argument("--drop", type=float, default=0.0)
    parser.add_argument("--kill_after", type=float)
    parser.add_argument("--scenario_text", default="{}")
    args = parser.parse_args()
    station = subprocess.Popen(
        [*CLI, "station", args.scenario, "--scenario_text", args.scenario_text,
         "--drop_images", str(args.drop)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
        text=True)
    lines = [station.stdout.readline()]  # "station: serving ..." once it simulates
    start = time.monotonic()
    run = subprocess.Popen(
        [*CLI, "run", args.scenario, "--scenario_text", args.scenario_text, "--out", args.out,
         "--no-figures"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    killed_at = None
    if args.kill_after is not None:
        time.sleep(args.kill_after)
        station.kill()
        killed_at = time.monotonic()
    out, err = run.communicate(timeout=600)
    ended = time.monotonic()
    if station.poll() is None:
        station.send_signal(signal.SIGINT)
    rest, _ = station.communicate(timeout=60)
    print(json.dumps({
        "run_rc": run.returncode, "run_stdout": out[-3000:], "run_stderr": err[-3000:],
        "run_wall_s": ended - start,
        "exit_after_kill_s": None if killed_at is None else ended - killed_at,
        "station": (lines[0] + rest)[-3000:], "station_rc": station.returncode}))


if __name__ == "__main__":
    main()
