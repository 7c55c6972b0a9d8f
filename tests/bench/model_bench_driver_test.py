#!/usr/bin/python3
"""bench/run_model_bench.py says what it is doing while it runs (minutes with the defaults).

Runs it on the cheapest architecture with a tiny --min-time and checks: exit 0, one progress
line on stderr per step and a last one, and the Markdown table on stdout.

usage: model_bench_driver_test.py --source DIR --bench MODEL_BENCH
"""
import argparse
import os
import re
import subprocess
import sys


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--source", required=True)
    parser.add_argument("--bench", required=True)
    args = parser.parse_args()
    run = subprocess.run(
        ["/usr/bin/python3", os.path.join(args.source, "bench", "run_model_bench.py"),
         "--bench", args.bench, "--min-time", "0.01", "--arch", "constant_velocity"],
        capture_output=True, text=True, timeout=600)
    failures = []
    if run.returncode != 0:
        failures.append(f"exit {run.returncode}: {run.stderr[-2000:]}")
    steps = re.findall(r"^run_model_bench: \[(\d)/2 after \d+:\d\d\] (.*)$", run.stderr, re.M)
    if steps != [("1", "model_bench, constant_velocity"), ("2", "PyTorch, constant_velocity")]:
        failures.append(f"progress lines {steps} in\n{run.stderr}")
    if not re.search(r"^run_model_bench: done after \d+:\d\d$", run.stderr, re.M):
        failures.append(f"no last progress line in\n{run.stderr}")
    if "| constant_velocity | batch 256 |" not in run.stdout:
        failures.append(f"no table on stdout:\n{run.stdout}")
    for failure in failures:
        print("FAIL", failure)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
