"""Run a station and a controller as two processes on one LCM bus, and report what happened
as one JSON line. Run inside a network namespace of its own (test_two_processes.py does):

    python link_run.py SCENARIO OUT [--drop F] [--kill_after S] [--scenario_text YAML]

``--kill_after S`` kills the station S seconds after the controller has begun to simulate.
"""

import argparse
import json
import re
import signal
import subprocess
import sys
import threading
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
    # The run's progress lines ("simulated 2.50 / 20.00 s ...") on stderr, read as they come.
    err_lines, started = [], threading.Event()

    def read_errors():
        for line in run.stderr:
            err_lines.append(line)
            if re.search(r"simulated \S+ /", line):  # the first comes as the simulation starts
                started.set()
        started.set()

    reader = threading.Thread(target=read_errors, daemon=True)
    reader.start()
    killed_at = None
    if args.kill_after is not None:  # counted from when the controller has begun to simulate
        started.wait(timeout=300)
        time.sleep(args.kill_after)
        station.kill()
        killed_at = time.monotonic()
    out = run.stdout.read()
    run.wait(timeout=600)
    reader.join(timeout=60)
    err = "".join(err_lines)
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
