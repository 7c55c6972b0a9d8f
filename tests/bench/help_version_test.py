#!/usr/bin/env python3
"""Every binary answers --help with its usage and --version with its version line, exit 0.

Runs each NAME=PATH given with --help, then with --version, and checks: exit code 0, --help's
standard output holding a "usage: NAME" line, --version's first line being
"NAME VERSION (commit COMMIT)". A benchmark that ran instead prints its results, not these; a
server that took the flag for an address would listen until the hang guard stops it.

usage: help_version_test.py NAME=PATH...
"""
import re
import subprocess
import sys

# A hang guard only (a server that listens instead of answering runs until killed).
WAIT_S = 120


def check(name, path, flag):
    try:
        run = subprocess.run([path, flag], capture_output=True, text=True, timeout=WAIT_S,
                             stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired:
        return f"{name} {flag}: still running after {WAIT_S} s (it did not answer the flag)"
    if run.returncode != 0:
        return f"{name} {flag}: exit {run.returncode}\n{run.stdout[-800:]}{run.stderr[-800:]}"
    lines = run.stdout.splitlines()
    if flag == "--help":
        if not any(line.startswith(f"usage: {name}") for line in lines):
            return f"{name} --help: no 'usage: {name}' line in\n{run.stdout[:800]}"
    elif not re.fullmatch(rf"{re.escape(name)} \S+ \(commit \S*\)", lines[0] if lines else ""):
        return f"{name} --version: not 'NAME VERSION (commit C)': {run.stdout[:200]!r}"
    return None


def main(argv):
    if not argv:
        print(__doc__, file=sys.stderr)
        return 2
    failures = []
    for arg in argv:
        name, _, path = arg.partition("=")
        for flag in ("--help", "--version"):
            failure = check(name, path, flag)
            if failure:
                failures.append(failure)
    for failure in failures:
        print("FAIL", failure)
    print(f"{len(argv)} binaries, {len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
