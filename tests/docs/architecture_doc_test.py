#!/usr/bin/env python3
"""docs/ARCHITECTURE.md must describe the tree as it is, so that it cannot go stale silently.

Checks, against the source tree:
  - every module folder (each top-level folder, and each folder inside model/, server/, proto/,
    tests/ and bench/) is named as `folder/` in the first column of a table of the page's
    "## Modules" section, and every folder named there exists;
  - the text dependency list of "## Dependencies" (one target per line, then its direct links)
    has one line per library and executable that the CMakeLists outside tests/ define, and those
    lines' links are exactly the targets each one's target_link_libraries names;
  - every docs/*.md page, and every folder of docs/ that holds pages (benchmarks/, results/),
    is named in "## Documentation".
A folder counts when it holds a file, build trees (build*/, out/) and caches aside.

usage: architecture_doc_test.py --source DIR
"""
import argparse
import glob
import os
import re
import sys

DOC = os.path.join("docs", "ARCHITECTURE.md")
# Folders whose subfolders are modules of their own.
LAYERED = ("model", "server", "proto", "tests", "bench")


def ignored(name):
    return (name.startswith(".") or name.startswith("build") or name in ("out", "__pycache__")
            or name.endswith(".egg-info"))


def holds_a_file(path):
    for root, dirs, files in os.walk(path):
        dirs[:] = [d for d in dirs if not ignored(d)]
        if any(not f.endswith(".pyc") for f in files):
            return True
    return False


def subfolders(source, rel):
    base = os.path.join(source, rel)
    return sorted(os.path.join(rel, d) if rel else d for d in os.listdir(base)
                  if not ignored(d) and os.path.isdir(os.path.join(base, d))
                  and holds_a_file(os.path.join(base, d)))


def module_folders(source):
    top = subfolders(source, "")
    return top + [f for layer in LAYERED if layer in top for f in subfolders(source, layer)]


def section(text, heading):
    """The lines of the '## heading' section, up to the next '## ' heading."""
    match = re.search(rf"^## {re.escape(heading)}\n(.*?)(?=^## |\Z)", text, re.M | re.S)
    return match.group(1).splitlines() if match else []


def named_folders(lines):
    """The `folder/` names in the first cell of every table row."""
    names = set()
    for line in lines:
        if line.startswith("|") and not line.startswith("|---"):
            first_cell = line.split("|")[1]
            names.update(n.rstrip("/") for n in re.findall(r"`([^`*]+/)`", first_cell))
    return names


def dependency_list(lines):
    """{target: set of links} from the ```text block of the section."""
    inside, listed = False, {}
    for line in lines:
        if line.startswith("```"):
            if inside:
                break
            inside = line.strip() == "```text"
            continue
        if inside and line.strip():
            target, _, links = line.strip().partition(" ")
            listed[target] = {w for w in re.split(r"[\s,]+", links) if w}
    return listed


def cmake_links(source):
    """{target: set of the project's own targets it links}, for the CMakeLists outside tests/."""
    texts = []
    for path in glob.glob(os.path.join(source, "**", "CMakeLists.txt"), recursive=True):
        rel = os.path.relpath(path, source)
        if rel.split(os.sep)[0] == "tests" or any(ignored(p) for p in rel.split(os.sep)[:-1]):
            continue
        with open(path, encoding="utf-8") as f:
            texts.append(re.sub(r"#.*", "", f.read()))
    text = "\n".join(texts)
    targets = set(re.findall(r"\badd_(?:library|executable)\(\s*([\w-]+)", text))
    links = {t: set() for t in targets}
    for target, args in re.findall(r"\btarget_link_libraries\(\s*([\w-]+)([^)]*)\)", text):
        if target in links:
            links[target] |= set(args.split()) & targets
    return links


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--source", required=True)
    source = parser.parse_args().source
    with open(os.path.join(source, DOC), encoding="utf-8") as f:
        text = f.read()
    failed = []

    named = named_folders(section(text, "Modules"))
    actual = module_folders(source)
    for folder in actual:
        if folder not in named:
            failed.append(f"{DOC}: the module tables do not name `{folder}/`")
    for folder in sorted(named):
        if not os.path.isdir(os.path.join(source, folder)):
            failed.append(f"{DOC}: the module tables name `{folder}/`, which does not exist")

    listed = dependency_list(section(text, "Dependencies"))
    built = cmake_links(source)
    if not listed:
        failed.append(f"{DOC}: no ```text dependency list under ## Dependencies")
    for target in sorted(built.keys() - listed.keys()):
        failed.append(f"{DOC}: the dependency list has no line for {target}")
    for target in sorted(listed.keys() - built.keys()):
        failed.append(f"{DOC}: the dependency list names {target}, which no CMakeLists defines")
    for target in sorted(built.keys() & listed.keys()):
        if listed[target] != built[target]:
            missing = ", ".join(sorted(built[target] - listed[target])) or "-"
            extra = ", ".join(sorted(listed[target] - built[target])) or "-"
            failed.append(f"{DOC}: {target}'s links differ from its CMakeLists "
                          f"(missing: {missing}; not linked: {extra})")

    pages = "\n".join(section(text, "Documentation"))
    expected = [os.path.basename(p) for p in glob.glob(os.path.join(source, "docs", "*.md"))]
    folders = {os.path.basename(os.path.dirname(p)) + "/"
               for p in glob.glob(os.path.join(source, "docs", "*", "*.md"))}
    for name in sorted(expected) + sorted(folders):
        if not re.search(rf"(?<![\w/.]){re.escape(name)}", pages):
            failed.append(f"{DOC}: ## Documentation does not name {name}")

    for f in failed:
        print("FAIL", f)
    print(f"{len(actual)} module folders, {len(built)} targets, {len(expected)} pages checked, "
          f"{len(failed)} failed")
    return 1 if failed or not actual or not built else 0


if __name__ == "__main__":
    sys.exit(main())
