#!/usr/bin/env python3
"""Every command the documentation shows still works.

    check_commands.py parse REPO_ROOT POSEGEN_BINARY
        Extracts every shell command from the code blocks of README.md, docs/*.md, scripts/README.md
        and results/humanact12/README.md and checks that it would run: a posegen command names a
        real subcommand and only options that subcommand (`posegen SUB --help`) has;
        `scripts/reproduce-ablation.sh` accepts its options (`--dry-run`); and every file or folder
        of the repository a command reads exists. Outputs, placeholders (RUN_DIR, OUT.md: a name with
        capitals) and folders that earlier commands make (out/, runs/) are not looked for; paths in
        ../shared only where it is there. Long commands (hours of training) are checked, not run.
    check_commands.py quickstart REPO_ROOT POSEGEN_BINARY SCRATCH
        Runs the README's quick-start block as written, in SCRATCH with build/ linked to the real
        build, and checks what it wrote.

Prints one line per problem, naming the page and line, and exits 1 if there is any.
"""
import glob
import os
import re
import shlex
import subprocess
import sys

PAGES = ["README.md", "docs/*.md", "scripts/README.md", "results/humanact12/README.md"]
FENCE_LANGUAGES = {"", "sh", "bash", "shell", "console"}
# Options whose value is something a command writes, not something it reads.
OUTPUT_OPTIONS = {"--out", "--json", "--markdown", "--gif", "--mp4", "--bvh", "--npy", "--labels-out",
                  "--predictions", "--runs", "--results"}
MADE_BY_COMMANDS = ("out/", "runs/", "/tmp/", "build/")
REPOSITORY_FOLDERS = ("scripts/", "models/", "results/", "datasets/", "configs/", "tests/", "docs/",
                      "skeletons/", "bench/", "web/", "src/", "cmake/", "fuzz/")
PATH_SUFFIXES = (".npy", ".bvh", ".json", ".md", ".png", ".gif", ".mp4", ".html", ".csv", ".tar", ".pt",
                 ".svg", ".pdf", ".sh", ".py", ".cpp")


def code_blocks(text):
    """(first line number, [lines]) for each fenced shell block and each indented block."""
    blocks, lines, i = [], text.split("\n"), 0
    while i < len(lines):
        line = lines[i]
        fence = re.match(r"^```(\w*)\s*$", line)
        if fence:
            start, body = i + 2, []
            i += 1
            while i < len(lines) and not lines[i].startswith("```"):
                body.append(lines[i])
                i += 1
            if fence.group(1) in FENCE_LANGUAGES:
                blocks.append((start, body))
        elif line.startswith("    ") and (i == 0 or not lines[i - 1].strip()) and line.strip():
            start, body = i + 1, []
            while i < len(lines) and (lines[i].startswith("    ") or not lines[i].strip()):
                body.append(lines[i][4:])
                i += 1
            while body and not body[-1].strip():
                body.pop()
            blocks.append((start, body))
            continue
        i += 1
    return blocks


def commands(block_start, body):
    """Joins continuation lines; yields (line number, command text)."""
    pending, pending_line = "", None
    for offset, line in enumerate(body):
        if pending_line is None:
            pending_line = block_start + offset
        stripped = line.rstrip()
        if stripped.endswith("\\"):
            pending += stripped[:-1] + " "
            continue
        pending += stripped
        if pending.strip():
            yield pending_line, pending.strip()
        pending, pending_line = "", None


def is_placeholder(token):
    name = os.path.basename(token.rstrip("/"))
    return bool(re.search(r"[A-Z]", name)) or "..." in token


def looks_like_path(token):
    return token.startswith(REPOSITORY_FOLDERS) or token.startswith("../shared") or (
        "/" in token and token.endswith(PATH_SUFFIXES))


class Checker:
    def __init__(self, repo, binary):
        self.repo, self.binary, self.problems, self.checked = repo, binary, [], 0
        # Where the docs' ../shared lies: $POSEGEN_SHARED if set (as for every test), else beside the checkout.
        self.shared_root = os.environ.get("POSEGEN_SHARED") or os.path.join(repo, "..", "shared")
        self.shared = os.path.isdir(self.shared_root)
        self.help = {}
        top = subprocess.run([binary, "--help"], capture_output=True, text=True).stdout
        self.subcommands = set(re.findall(r"^  ([a-z][a-z-]+)\s{2,}", top.split("Subcommands:")[1], re.M))

    def options_of(self, subcommand):
        if subcommand not in self.help:
            text = subprocess.run([self.binary, subcommand, "--help"], capture_output=True, text=True).stdout
            self.help[subcommand] = set(re.findall(r"(--[a-z0-9][a-z0-9-]*)", text)) | {"--help", "--threads"}
        return self.help[subcommand]

    def problem(self, where, text):
        self.problems.append(f"{where}: {text}")

    def check_path(self, where, token):
        if not looks_like_path(token) or is_placeholder(token) or token.startswith(MADE_BY_COMMANDS):
            return
        if token.startswith("../shared") and not self.shared:
            return
        path = token.split("=", 1)[-1]
        on_disk = (os.path.join(self.shared_root, path[len("../shared/"):]) if path.startswith("../shared/")
                   else os.path.join(self.repo, path))
        if not os.path.exists(on_disk):
            self.problem(where, f"'{path}' does not exist")

    def check(self, where, text):
        synopsis = bool(re.search(r"[\[\]()|]", text.replace("$(", "")))
        try:
            tokens = shlex.split(re.sub(r"[\[\]()|]", " ", text) if synopsis else text, comments=True)
        except ValueError as error:
            self.problem(where, f"does not parse as a shell command ({error})")
            return
        while tokens and (re.match(r"^[A-Z_]+=", tokens[0]) or tokens[0] in ("nohup", "time", "bash", "sudo")):
            tokens.pop(0)
        if not tokens:
            return
        self.checked += 1
        program = tokens[0]
        if program in ("posegen", "build/posegen") or program.endswith("/posegen-bin"):
            self.check_posegen(where, tokens[1:], synopsis)
        elif program.startswith("scripts/"):
            if not os.path.isfile(os.path.join(self.repo, program)):
                self.problem(where, f"'{program}' does not exist")
            elif program == "scripts/reproduce-ablation.sh" and not synopsis:
                done = subprocess.run(["bash", program, *tokens[1:], "--dry-run"], cwd=self.repo,
                                      capture_output=True, text=True, env={**os.environ, "POSEGEN_BIN": self.binary})
                if done.returncode != 0:
                    self.problem(where, f"{program} refuses its options: {done.stderr.strip().splitlines()[:1]}")
            for token in tokens[1:]:
                self.check_path(where, token)
        else:
            for token in tokens:
                self.check_path(where, token)

    def check_posegen(self, where, arguments, synopsis):
        while arguments and arguments[0].startswith("--threads"):
            arguments = arguments[2:] if arguments[0] == "--threads" else arguments[1:]
        if not arguments or arguments[0] in ("--help", "-h"):
            return
        subcommand = arguments[0]
        if subcommand == "COMMAND":
            return
        if subcommand not in self.subcommands:
            self.problem(where, f"posegen has no subcommand '{subcommand}'")
            return
        options = self.options_of(subcommand)
        previous = None
        for token in arguments[1:]:
            if token.startswith("--"):
                name = token.split("=", 1)[0]
                if name not in options:
                    self.problem(where, f"posegen {subcommand} has no option {name}")
            elif not synopsis and previous not in OUTPUT_OPTIONS:
                self.check_path(where, token)
            previous = token if token.startswith("--") else None


def parse(repo, binary):
    checker = Checker(repo, binary)
    pages = sorted({page for pattern in PAGES for page in glob.glob(os.path.join(repo, pattern))})
    for page in pages:
        name = os.path.relpath(page, repo)
        with open(page, encoding="utf-8") as file:
            text = file.read()
        for start, body in code_blocks(text):
            for line, command in commands(start, body):
                checker.check(f"{name}:{line}", command)
    for problem in checker.problems:
        print(problem)
    print(f"{checker.checked} commands in {len(pages)} pages checked, {len(checker.problems)} problems"
          + ("" if checker.shared else " (../shared absent: its paths not looked for)"))
    return 1 if checker.problems or checker.checked == 0 else 0


def quickstart(repo, binary, scratch):
    with open(os.path.join(repo, "README.md"), encoding="utf-8") as file:
        section = file.read().split("## Quick start\n", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```sh\n(.*?)```", section, re.S)
    if len(blocks) != 1:
        print(f"README.md: the quick start has {len(blocks)} ```sh blocks, not one")
        return 1
    os.makedirs(scratch, exist_ok=True)
    build = os.path.join(scratch, "build")
    if not os.path.lexists(build):
        os.symlink(os.path.dirname(os.path.abspath(binary)), build)
    done = subprocess.run(["bash", "-e", "-x", "-c", blocks[0]], cwd=scratch, capture_output=True, text=True)
    print(done.stdout + done.stderr)
    if done.returncode != 0:
        print(f"README.md: the quick start failed with status {done.returncode}")
        return 1
    problems = []
    outputs = re.findall(r"\bout/[\w.-]+", blocks[0])
    for output in sorted(set(outputs)):
        path = os.path.join(scratch, output)
        if not os.path.isfile(path) or os.path.getsize(path) == 0:
            problems.append(f"README.md: the quick start did not write {output}")
    bvh = [o for o in outputs if o.endswith(".bvh")]
    for output in bvh:
        with open(os.path.join(scratch, output), encoding="utf-8", errors="replace") as file:
            if not file.read(9) == "HIERARCHY":
                problems.append(f"README.md: {output} is not a BVH file")
    for problem in problems:
        print(problem)
    print(f"quick start: {len(set(outputs))} outputs checked, {len(problems)} problems")
    return 1 if problems or not outputs else 0


def main():
    if len(sys.argv) >= 4 and sys.argv[1] == "parse":
        return parse(sys.argv[2], sys.argv[3])
    if len(sys.argv) >= 5 and sys.argv[1] == "quickstart":
        return quickstart(sys.argv[2], sys.argv[3], sys.argv[4])
    sys.exit(__doc__)


if __name__ == "__main__":
    sys.exit(main())
