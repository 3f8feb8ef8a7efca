#!/usr/bin/env python3
"""Fails when the tree points outside itself, or at a page or section of docs/
that does not exist.

The repository stands alone: every fact a comment, help text, config or test
relies on is in docs/ (docs/spec.md is the index). So, over every tracked text
file (tests and docs included):
- no pointer at a specification outside the tree, nor at an issue number
  (say what the behaviour is instead);
- every page of docs/ named by its path from the top, and every relative link
  between the pages of docs/, exists, and so does its `#anchor`: a heading of that page in
  GitHub's slug style (lower case, punctuation dropped, spaces to '-', '-1',
  '-2' … for repeats).
Run by scripts/check-format.sh; takes well under a second.
"""
import os
import re
import subprocess
import sys

# Built from parts so that this file does not match its own patterns.
_SPEC = "SP" + "EC"
FORBIDDEN = [
    (re.compile(r"\.\./" + "shared"), "a path outside the repository"),
    (re.compile(r"\b" + _SPEC + r"\b"), "the outside specification (point at docs/spec.md and its pages)"),
    (re.compile(r"\b[Ii]ss" + r"ues?\s*#?\s*\d"), "an issue number (say what the behaviour is)"),
]
DOC_REF = re.compile(r"\bdocs/([A-Za-z0-9_.-]+\.md)(#[A-Za-z0-9_%-]+)?")
MD_LINK = re.compile(r"\]\(([^)\s]*?)\)")
FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")


def slug(text):
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # a link: its text
    text = text.strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)  # \w keeps letters of any script, digits, _
    return text.replace(" ", "-")


def anchors(path, cache={}):
    if path not in cache:
        found, seen, fenced = set(), {}, False
        with open(path, encoding="utf-8") as f:
            for line in f:
                if FENCE.match(line):
                    fenced = not fenced
                    continue
                m = None if fenced else HEADING.match(line)
                if not m:
                    continue
                s = slug(m.group(2))
                n = seen.get(s, 0)
                seen[s] = n + 1
                found.add(s if n == 0 else f"{s}-{n}")
        cache[path] = found
    return cache[path]


def check_target(page, anchor, where, problems):
    if not os.path.isfile(page):
        problems.append(f"{where}: {page} does not exist")
    elif anchor and anchor not in anchors(page):
        problems.append(f"{where}: {page} has no section '#{anchor}'")


def main():
    os.chdir(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
    files = subprocess.run(["git", "ls-files", "-z"], check=True, capture_output=True).stdout
    problems = []
    for name in files.decode().split("\0"):
        if not name or not os.path.isfile(name):
            continue  # deleted in the work tree, or a submodule
        with open(name, "rb") as f:
            data = f.read()
        if b"\0" in data[:8192]:
            continue  # binary
        text = data.decode("utf-8", errors="replace")
        is_doc = name.startswith("docs/") and name.endswith(".md")
        for lineno, line in enumerate(text.splitlines(), 1):
            where = f"{name}:{lineno}"
            for pattern, what in FORBIDDEN:
                m = pattern.search(line)
                if m:
                    problems.append(f"{where}: '{m.group(0)}' points at {what}")
            for m in DOC_REF.finditer(line):
                check_target("docs/" + m.group(1), (m.group(2) or "#")[1:], where, problems)
            if not is_doc:
                continue
            for m in MD_LINK.finditer(line):
                target = m.group(1)
                if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("/"):
                    continue  # a URL, or an absolute path on the rig
                page, _, anchor = target.partition("#")
                if page and not page.endswith(".md"):
                    continue  # an image or a source file: not a page
                page = os.path.normpath(os.path.join("docs", page)) if page else name
                check_target(page, anchor, where, problems)
    for p in problems:
        print(p, file=sys.stderr)
    if problems:
        print(f"check-pointers: {len(problems)} problem(s)", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
