#!/usr/bin/env python3
"""The repository speaks of what posegen is, not of how it was built: no numbered work periods,
tracker numbers, clock times or "this machine" in any tracked text file. CHANGELOG.md, where
superseded figures live by date, is the one exception.

    check_history.py REPO_ROOT

Prints each offending line as FILE:LINE: TEXT and exits 1; prints a count and exits 0 otherwise.
The file list is `git ls-files` (tracked files and untracked ones git does not ignore) where
REPO_ROOT is a git checkout, else every file under it.
"""
import os
import re
import subprocess
import sys

PATTERNS = [
    # \s: also a number wrapped onto the next line of a paragraph.
    (re.compile(r"\bsessions?\s+[0-9]", re.IGNORECASE), "a numbered work period"),
    (re.compile(r"\b(this|last|previous|next|that) session\b", re.IGNORECASE), "a work period"),
    (re.compile(r"\bissues? #[0-9]", re.IGNORECASE), "a tracker number"),
    (re.compile(r"\b[0-9]{2}:[0-9]{2}(:[0-9]{2})? ?UTC\b"), "a clock time"),
    (re.compile(r"\bthis machine\b", re.IGNORECASE), "\"this machine\""),
]
ALLOWED = {"CHANGELOG.md"}
BINARY_SUFFIXES = {".pt", ".npy", ".png", ".gif", ".tar", ".pdf", ".mp4", ".zip", ".gz"}
# This file names the patterns it looks for.
SELF = os.path.join("tests", "docs", "check_history.py")


def tracked_files(root):
    try:
        listed = subprocess.run(["git", "-C", root, "ls-files", "-z", "--cached", "--others", "--exclude-standard"], check=True, capture_output=True).stdout
        return [name for name in listed.decode().split("\0") if name]
    except (OSError, subprocess.CalledProcessError):
        skip = {".git", "build", "runs", "node_modules", "out"}
        names = []
        for folder, subfolders, files in os.walk(root):
            subfolders[:] = [s for s in subfolders if s not in skip]
            names += [os.path.relpath(os.path.join(folder, f), root) for f in files]
        return names


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: check_history.py REPO_ROOT")
    root = sys.argv[1]
    offences, checked = [], 0
    for name in sorted(tracked_files(root)):
        if name in ALLOWED or name == SELF or os.path.splitext(name)[1].lower() in BINARY_SUFFIXES:
            continue
        path = os.path.join(root, name)
        if os.path.islink(path) or not os.path.isfile(path):
            continue
        with open(path, "rb") as file:
            data = file.read()
        if b"\0" in data[:4096]:
            continue  # binary
        checked += 1
        text = data.decode("utf-8", errors="replace")
        for pattern, what in PATTERNS:
            for match in pattern.finditer(text):
                number = text.count("\n", 0, match.start()) + 1
                line = text.split("\n")[number - 1]
                offences.append(f"{name}:{number}: {what}: {line.strip()[:160]}")
    for offence in offences:
        print(offence)
    if offences:
        print(f"{len(offences)} lines of build history in {checked} tracked text files "
              "(superseded figures belong in CHANGELOG.md, by date)")
        return 1
    print(f"no build history in {checked} tracked text files")
    return 0


if __name__ == "__main__":
    sys.exit(main())
