"""The README's examples run, and the docs' links and citation anchors resolve.

Every fenced ``python`` and ``bash`` block of README.md is run: python blocks are exec'd in a fresh namespace (their
stdout is compared with a following ``text`` block introduced by "Expected output:"), bash blocks run line by line
through the shell from the repository root. A block preceded by ``<!-- readme-test: skip (reason) -->`` is not run;
the reason is mandatory.

Long runs are shortened by substituting the documented long values (:data:`SHORTER`), and every ``runs/`` path is
redirected into one temporary folder shared by the bash blocks (in README order, so a block may resume or export an
earlier block's run); nothing is written into the checkout.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = ROOT / "docs"

SKIP_RE = re.compile(r"<!--\s*readme-test:\s*skip\s*\((?P<reason>[^)]+)\)\s*-->")
FENCE_RE = re.compile(r"^```(?P<lang>[A-Za-z0-9_-]*)\s*$")

SHORTER: tuple[tuple[str, str], ...] = (
    # train.rl: a few agent steps on 2 s episodes, one env, no evaluation
    ("--timesteps 30000", "--timesteps 64 --n-envs 1 --duration 2 --eval-freq 0 --no-final-eval "
                          "--hp n_steps=64 --hp batch_size=32"),
    ("--timesteps 60000", "--timesteps 128"),
    # train.optimize: two tiny generations, then two more on resume
    ("--budget-evals 48", "--budget-evals 4"),
    ("--budget-evals 96", "--budget-evals 8"),
    ("--popsize 8", "--popsize 4"),
    ("--duration 20", "--duration 2"),
    # evaluations: one seed, one random command, short runs, no step study
    ("--duration 70", "--duration 8"),
    ("--transient --seeds 40", "--transient --protocols L --seeds 1"),
    ("--seeds 20", "--seeds 1"),
    ("--seeds 10", "--seeds 1"),
    ("--commands 20", "--commands 1"),
    ("--speeds 1.2:1.75:0.05", "--speeds 1.5"),
    ("--steps 1.25e-4,6.25e-5,3.125e-5", '--steps ""'),
    ("--steps 1.25e-4,6.25e-5", '--steps ""'),
    ("--workers 2", "--workers 0"),   # in this process (the process pool has its own tests)
)
"""(documented value, value used by this test) pairs, applied to bash commands in order."""


class Block(NamedTuple):
    """One fenced block of a markdown file."""

    lang: str
    line: int            # 1-based line of the opening fence
    text: str
    skip_reason: str | None
    expected: str | None  # stdout expected from a python block ("Expected output:" text block after it)


def parse_blocks(markdown: str) -> list[Block]:
    """The fenced blocks of ``markdown`` with their skip marker and expected output."""
    lines = markdown.splitlines()
    raw: list[tuple[str, int, str, str | None, str]] = []
    i = 0
    while i < len(lines):
        m = FENCE_RE.match(lines[i])
        if not m:
            i += 1
            continue
        start, lang = i, m.group("lang")
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        before = [ln for ln in lines[:start] if ln.strip()]
        prev = before[-1] if before else ""
        skip = SKIP_RE.search(prev)
        raw.append((lang, start + 1, "\n".join(lines[start + 1:j]), skip.group("reason") if skip else None, prev))
        i = j + 1
    blocks: list[Block] = []
    for k, (lang, line, text, skip, _) in enumerate(raw):
        nxt = raw[k + 1] if k + 1 < len(raw) else None
        expected = None
        if lang == "python" and nxt and nxt[0] == "text" and nxt[4].strip().lower().startswith("expected output"):
            expected = nxt[2]
        blocks.append(Block(lang, line, text, skip, expected))
    return blocks


def shell_commands(text: str) -> list[str]:
    """The commands of a bash block: continuation lines joined, comments and blank lines dropped."""
    joined = re.sub(r"\\\n\s*", " ", text)
    out = []
    for ln in joined.splitlines():
        cmd = ln.split(" #", 1)[0].strip() if not ln.lstrip().startswith("#") else ""
        if cmd:
            out.append(cmd)
    return out


def shortened(cmd: str, runs_dir: Path) -> str:
    """``cmd`` with the long values of :data:`SHORTER` replaced, ``python`` this interpreter, ``runs/`` redirected."""
    for long, short in SHORTER:
        cmd = cmd.replace(long, short)
    cmd = re.sub(r"(^|\s)python(\s)", lambda m: f"{m.group(1)}{shlex.quote(sys.executable)}{m.group(2)}", cmd)
    return cmd.replace("runs/", f"{runs_dir}/")


BLOCKS = parse_blocks(README.read_text(encoding="utf-8"))
RUNNABLE = [b for b in BLOCKS if b.lang in ("python", "bash") and b.skip_reason is None]


def _id(b: Block) -> str:
    return f"{b.lang}-line{b.line}"


def test_every_readme_code_block_is_run_or_skipped_with_a_reason():
    runnable_langs = {"python", "bash"}
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 350
    for b in BLOCKS:
        assert b.lang in runnable_langs | {"text", "bibtex", ""}, f"line {b.line}: unexpected language {b.lang!r}"
        if b.skip_reason is not None:
            assert b.skip_reason.strip(), f"line {b.line}: a skip needs a reason"
    assert len(RUNNABLE) >= 8


@pytest.mark.parametrize("block", [b for b in RUNNABLE if b.lang == "python"], ids=_id)
def test_readme_python_example_runs_and_prints_its_expected_output(block: Block, monkeypatch):
    monkeypatch.chdir(ROOT)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(block.text, f"README.md:{block.line}", "exec"), {"__name__": "__readme__"})
    if block.expected is not None:
        assert out.getvalue().strip() == block.expected.strip()


@pytest.fixture(scope="module")
def runs_dir(tmp_path_factory) -> Path:
    """One ``runs/`` folder for all bash blocks, so that a block can resume or export an earlier block's run."""
    return tmp_path_factory.mktemp("readme") / "runs"


@pytest.mark.parametrize("block", [b for b in RUNNABLE if b.lang == "bash"], ids=_id)
def test_readme_shell_example_exits_zero(block: Block, runs_dir: Path):
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "PYTHONPATH": str(ROOT)}
    for cmd in shell_commands(block.text):
        run = subprocess.run(shortened(cmd, runs_dir), shell=True, cwd=ROOT, env=env,
                             capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, f"{cmd}\n--- stdout\n{run.stdout[-3000:]}\n--- stderr\n{run.stderr[-3000:]}"


def github_anchor(heading: str) -> str:
    """GitHub's anchor of a markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors_of(path: Path) -> set[str]:
    return {github_anchor(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+)$", path.read_text(encoding="utf-8"), re.M)}


def _check_target(source: Path, target: str) -> str | None:
    """None if ``target`` (a relative link, optionally with #anchor) resolves from ``source``, else a message."""
    path_part, _, anchor = target.partition("#")
    dest = (source.parent / path_part).resolve() if path_part else source
    if not dest.exists():
        return f"{source.name}: missing file {target}"
    if anchor and dest.suffix == ".md" and anchor not in anchors_of(dest):
        return f"{source.name}: no anchor #{anchor} in {dest.name}"
    return None


def _tracked_files(*patterns: str) -> list[Path]:
    out = subprocess.run(["git", "ls-files", *patterns], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    return [ROOT / line for line in out.splitlines() if (ROOT / line).is_file()]


def test_docs_links_resolve():
    problems = []
    for md in [README, ROOT / "CHANGELOG.md", ROOT / "eval" / "results" / "README.md", *sorted(DOCS.glob("*.md"))]:
        for target in re.findall(r"\]\(([^)\s]+)\)", md.read_text(encoding="utf-8")):
            if not target.startswith(("http://", "https://", "mailto:")):
                problems.append(_check_target(md, target))
    problems = [p for p in problems if p]
    assert not problems, "\n".join(problems)


def test_every_docs_citation_in_code_and_data_resolves_to_a_heading():
    cited = re.compile(r"docs/([a-z_]+\.md)(?:#([a-z0-9_-]+))?")
    problems = set()
    for f in _tracked_files("*.py", "*.json", "*.md", "*.toml"):
        for page, anchor in cited.findall(f.read_text(encoding="utf-8")):
            problem = _check_target(README, f"docs/{page}" + (f"#{anchor}" if anchor else ""))
            if problem:
                problems.add(f"{f.relative_to(ROOT)}: {problem}")
    assert not problems, "\n".join(sorted(problems))


def test_no_file_cites_a_document_outside_the_repository():
    outside = re.compile(r"(CONTROLLER|COMAN_MODEL|FITNESS|OPTIMIZED_PARAMS|REFERENCE_RESULTS|DESIGN|ERRATA)\.md")
    hits = [f"{f.relative_to(ROOT)}: {m.group(0)}" for f in _tracked_files()
            if f.suffix in (".py", ".md", ".json", ".toml", ".yml", ".txt", ".csv", ".tsv", "")
            for m in outside.finditer(f.read_text(encoding="utf-8", errors="replace"))]
    assert not hits, hits


def test_docs_carry_no_session_or_issue_numbers():
    pattern = re.compile(r"session [0-9]|sessions? [0-9]+|issue [0-9]+", re.I)
    files = [README, ROOT / "CHANGELOG.md", *DOCS.glob("*"), *(ROOT / "eval" / "results").rglob("*")]
    hits = [f"{f.name}: {m.group(0)}" for f in files if f.is_file() and f.suffix in (".md", ".tsv", ".json", ".csv")
            for m in pattern.finditer(f.read_text(encoding="utf-8"))]
    assert not hits, hits
