#!/usr/bin/env python3
"""The documentation's relative links must lead somewhere, and no page may outgrow its limit.

Reads README.md and every docs/**/*.md. Each Markdown link or image outside code (inline
`[text](target)` and reference definitions `[label]: target`) whose target has no URL scheme
must name an existing file or folder, relative to the page; a `#fragment` must be the anchor of
a heading of the page it names (or of the same page), as GitHub derives it: the heading's text
lower-cased, everything but letters, digits, `_`, `-` and spaces dropped, spaces turned into
`-`, and `-1`, `-2`, ... appended to repeats. A page is at most 400 lines, README.md at most
150: the pages are references, and the dated runs and investigations go to docs/benchmarks/ and
docs/results/. A broken link or a long page fails here with the file and line.

usage: doc_pages_test.py --source DIR
"""
import argparse
import glob
import os
import re
import sys
import unicodedata

import doc_check

MAX_LINES = {"README.md": 150}
DEFAULT_MAX_LINES = 400

INLINE_LINK = re.compile(r"!?\[(?:[^\]\\]|\\.)*\]\(\s*<?([^)\s>]*)>?(?:\s+\"[^\"]*\")?\s*\)")
REFERENCE = re.compile(r"^\s{0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+\"[^\"]*\")?\s*$")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
SCHEME = re.compile(r"^[A-Za-z][A-Za-z0-9+.-]*:")


def prose_lines(path):
    """Yields (line number, line) of a Markdown file outside fenced code blocks."""
    fence = None
    with open(path, encoding="utf-8") as f:
        for number, line in enumerate(f, 1):
            stripped = line.lstrip()
            marker = re.match(r"(`{3,}|~{3,})", stripped)
            if marker:
                if fence is None:
                    fence = marker.group(1)[0] * len(marker.group(1))
                    continue
                if stripped.startswith(fence):
                    fence = None
                    continue
            if fence is None:
                yield number, line.rstrip("\n")


def heading_text(raw):
    """The rendered text of a heading's Markdown: links and emphasis undone, code spans as is."""
    parts, last = [], 0
    for match in CODE_SPAN.finditer(raw):
        parts.append(prose_text(raw[last:match.start()]))
        parts.append(match.group(2).strip())
        last = match.end()
    parts.append(prose_text(raw[last:]))
    return "".join(parts)


def prose_text(text):
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return re.sub(r"\*+|(?<!\w)_+|_+(?!\w)", "", text)


def slug(text):
    kept = "".join(c for c in text.lower()
                   if c in " -_" or unicodedata.category(c)[0] in "LMN")
    return kept.replace(" ", "-")


_anchors = {}


def anchors(path):
    """The anchors of a page's headings."""
    if path not in _anchors:
        seen, found = {}, set()
        for _, line in prose_lines(path):
            match = re.match(r"^\s{0,3}#{1,6}\s+(.*?)\s*#*\s*$", line)
            if not match:
                continue
            base = slug(heading_text(match.group(1)))
            count = seen.get(base, 0)
            seen[base] = count + 1
            found.add(base if count == 0 else f"{base}-{count}")
        _anchors[path] = found
    return _anchors[path]


def links(path):
    """Yields (line number, target) of every link outside code."""
    for number, line in prose_lines(path):
        prose = CODE_SPAN.sub("", line)
        for match in INLINE_LINK.finditer(prose):
            yield number, match.group(1)
        match = REFERENCE.match(prose)
        if match:
            yield number, match.group(1)


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--source", required=True)
    source = parser.parse_args().source
    pages = [os.path.join(source, "README.md")] + sorted(
        glob.glob(os.path.join(source, "docs", "**", "*.md"), recursive=True))
    checked, failed = 0, []
    for page in pages:
        rel = os.path.relpath(page, source)
        with open(page, encoding="utf-8") as f:
            count = sum(1 for _ in f)
        limit = MAX_LINES.get(rel, DEFAULT_MAX_LINES)
        if count > limit:
            failed.append(f"{rel}: {count} lines, more than {limit}")
        for number, target in links(page):
            if not target or SCHEME.match(target):
                continue
            checked += 1
            where = f"{rel}:{number}: ({target})"
            file_part, _, fragment = target.partition("#")
            resolved = (os.path.normpath(os.path.join(os.path.dirname(page), file_part))
                        if file_part else page)
            if os.path.isabs(file_part):
                failed.append(f"{where}: an absolute path")
                continue
            if not os.path.exists(resolved):
                failed.append(f"{where}: {os.path.relpath(resolved, source)} does not exist")
                continue
            if fragment and resolved.endswith(".md") and fragment not in anchors(resolved):
                failed.append(f"{where}: {os.path.relpath(resolved, source)} has no heading "
                              f"#{fragment}")
    print(f"{len(pages)} pages")
    return doc_check.report(failed, checked, "relative links")


if __name__ == "__main__":
    sys.exit(main())
