#!/usr/bin/env python3
"""Every command line the documentation shows for a trajpred binary must still parse.

Reads the shell blocks (```sh / ```bash / ```) of README.md, docs/*.md and the dated records in
docs/'s folders (docs/benchmarks/*.md, docs/results/*.md), joins continued lines, expands the
NAME=value variables a block sets, and runs each invocation of trajpred, trajpred-server,
trajpred-client, trajpred-load or trajpred-soak (scripts/run.sh passes its arguments to
trajpred-server) from the build tree with Abseil's --only_check_args appended: the binary checks
every flag (known, of that subcommand, a value of its type) and exits without doing the work. A
stale flag in the docs fails here with the file and line that shows it.

usage: doc_commands_test.py --source DIR --build DIR
"""
import argparse
import glob
import os
import re
import shlex
import subprocess
import sys

import doc_check

BINARIES = {
    "trajpred": "train/trajpred",
    "trajpred-server": "server/trajpred-server",
    "trajpred-client": "client/trajpred-client",
    "trajpred-load": "client/trajpred-load",
    "trajpred-soak": "tests/soak/trajpred-soak",
}


def shell_blocks(path):
    """Yields (line number, logical line) of every shell code block of a Markdown file."""
    inside = False
    pending, start = "", 0
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            stripped = line.strip()
            if stripped.startswith("```"):
                if not inside:
                    inside = stripped in ("```", "```sh", "```bash", "```shell")
                else:
                    inside = False
                    yield None, None  # a block ends: its variables go
                continue
            if not inside:
                continue
            if not pending:
                start = number
            if stripped.endswith("\\"):
                pending += stripped[:-1] + " "
                continue
            yield start, pending + stripped
            pending = ""


def segments(line):
    """Splits a logical line into simple commands at ; && || | & (outside quotes)."""
    try:
        lexer = shlex.shlex(line, posix=True, punctuation_chars=";&|")
        lexer.whitespace_split = True
        lexer.commenters = "#"
        words = list(lexer)
    except ValueError:
        return []
    out, current = [], []
    for w in words:
        if w and set(w) <= set(";&|"):
            if current:
                out.append(current)
            current = []
        else:
            current.append(w)
    if current:
        out.append(current)
    return out


def invocations(path):
    variables = {}
    for number, line in shell_blocks(path):
        if number is None:
            variables = {}
            continue
        for words in segments(line):
            # A loop variable stands for its first value, so that "--seed=$k" checks as a seed.
            if len(words) >= 4 and words[0] == "for" and words[2] == "in":
                variables[words[1]] = words[3]
                continue
            while words and re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*=.*", words[0]):
                name, value = words[0].split("=", 1)
                variables[name] = value
                words = words[1:]
            # Wrappers that run the command after them.
            while words and words[0] in ("nice", "time"):
                words = words[3:] if words[:2] == ["nice", "-n"] else words[1:]
            if not words:
                continue
            words = [re.sub(r"\$\{?([A-Za-z_][A-Za-z0-9_]*)\}?",
                            lambda m: variables.get(m.group(1), m.group(0)), w) for w in words]
            program = os.path.basename(words[0])
            if program == "run.sh" and words[0].endswith("scripts/run.sh"):
                program, words = "trajpred-server", ["trajpred-server"] + words[1:]
            if program in BINARIES:
                yield number, program, words[1:]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--source", required=True)
    parser.add_argument("--build", required=True)
    args = parser.parse_args()
    docs = [os.path.join(args.source, "README.md")] + sorted(
        glob.glob(os.path.join(args.source, "docs", "*.md"))) + sorted(
        glob.glob(os.path.join(args.source, "docs", "*", "*.md")))
    checked, failed = 0, []
    for doc in docs:
        for number, program, argv in invocations(doc):
            binary = os.path.join(args.build, BINARIES[program])
            where = f"{os.path.relpath(doc, args.source)}:{number}"
            if not os.path.exists(binary):
                failed.append(f"{where}: {binary} is not built")
                continue
            run = subprocess.run([binary] + argv + ["--only_check_args"], cwd=args.source,
                                 capture_output=True, text=True, timeout=60)
            checked += 1
            if run.returncode != 0:
                failed.append(f"{where}: {program} {' '.join(argv)}\n    exit {run.returncode}: "
                              f"{(run.stderr or run.stdout).strip()}")
    return doc_check.report(failed, checked, "documented command lines")


if __name__ == "__main__":
    sys.exit(main())
