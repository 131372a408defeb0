"""Every ```python block of README.md runs as written, and so does every shell block marked to run.

Directives are HTML comments (invisible on GitHub) on the lines right before a block:

- ``<!-- readme-test: skip REASON -->``: do not run this block (a reason is required);
- ``<!-- readme-test: run -->``: run this ```bash block, each line a ``glocal ...`` command
  (comments after `` # `` are dropped); shell blocks without it are not run;
- ``<!-- readme-test: replace OLD -> NEW -->``: run the block with OLD replaced by NEW
  (smaller sizes for the test; the README shows the real ones).

Each block runs in a fresh process, in a scratch folder that mirrors the checkout (symlinks
to its top-level entries, and ``../shared`` when present), so relative paths in the README
resolve and files it writes land in the scratch folder. A block that reads ``../shared``
is skipped when that folder is absent.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tests.conftest import SHARED_BENCHMARKS

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DIRECTIVE = re.compile(r"^<!--\s*readme-test:\s*(skip|run|replace)\b(.*?)-->\s*$")
FENCE = re.compile(r"^```(\w*)\s*$")


@dataclass
class Block:
    line: int  # 1-based line of the opening fence
    lang: str
    code: str
    skip: str | None = None
    run: bool = False
    replace: list[tuple[str, str]] = field(default_factory=list)

    @property
    def id(self) -> str:
        return f"README.md:{self.line}:{self.lang or 'text'}"

    def text(self) -> str:
        code = self.code
        for old, new in self.replace:
            if old not in code:
                raise AssertionError(f"{self.id}: replace {old!r}: not in the block")
            code = code.replace(old, new)
        return code


def parse_readme(text: str) -> list[Block]:
    """The fenced blocks of ``text`` with the directives written right before each."""
    lines = text.splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        start = i
        j = i + 1
        while j < len(lines) and not lines[j].startswith("```"):
            j += 1
        if j == len(lines):
            raise AssertionError(f"README.md:{start + 1}: unclosed code block")
        block = Block(start + 1, m.group(1), "\n".join(lines[start + 1:j]) + "\n")
        k = start - 1
        while k >= 0 and lines[k].startswith("<!--"):
            d = DIRECTIVE.match(lines[k])
            if not d:
                raise AssertionError(f"README.md:{k + 1}: unknown directive {lines[k]!r}")
            kind, arg = d.group(1), d.group(2).strip()
            if kind == "skip":
                if not arg:
                    raise AssertionError(f"README.md:{k + 1}: `readme-test: skip` needs a reason")
                block.skip = arg
            elif kind == "run":
                block.run = True
            else:
                old, sep, new = arg.partition(" -> ")
                if not sep or not old:
                    raise AssertionError(f"README.md:{k + 1}: expected `replace OLD -> NEW`, got {arg!r}")
                block.replace.append((old, new))
            k -= 1
        blocks.append(block)
        i = j + 1
    return blocks


BLOCKS = parse_readme(README.read_text(encoding="utf-8"))
PYTHON = [b for b in BLOCKS if b.lang == "python"]
SHELL = [b for b in BLOCKS if b.lang in ("bash", "sh", "shell") and b.run]


@pytest.fixture
def scratch(tmp_path) -> Path:
    """A folder that looks like the checkout: its top-level entries linked, ../shared beside it."""
    work = tmp_path / "checkout"
    work.mkdir()
    for entry in ROOT.iterdir():
        if entry.name not in (".git", ".venv", "results", "runs") and not entry.name.startswith("."):
            (work / entry.name).symlink_to(entry)
    if SHARED_BENCHMARKS.is_dir():
        (tmp_path / "shared").symlink_to(SHARED_BENCHMARKS.parent)
    return work


def _skip_if_needed(block: Block) -> None:
    if block.skip:
        pytest.skip(f"{block.id}: {block.skip}")
    if "../shared" in block.code and not SHARED_BENCHMARKS.is_dir():
        pytest.skip(f"{block.id}: ../shared is not present beside the checkout")


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}


@pytest.mark.parametrize("block", PYTHON, ids=[b.id for b in PYTHON])
def test_python_block_runs(block, scratch):
    _skip_if_needed(block)
    script = scratch / "readme_block.py"
    script.write_text(block.text())
    proc = subprocess.run([sys.executable, str(script)], cwd=scratch, env=_env(), capture_output=True, text=True,
                          timeout=600, check=False)
    assert proc.returncode == 0, f"{block.id} failed:\n{proc.stderr[-3000:]}"


@pytest.mark.parametrize("block", SHELL, ids=[b.id for b in SHELL])
def test_shell_block_runs(block, scratch):
    _skip_if_needed(block)
    for raw in block.text().splitlines():
        line = raw.split(" # ")[0].strip()
        if not line:
            continue
        args = shlex.split(line)
        assert args[0] == "glocal", f"{block.id}: a block marked `run` holds only glocal commands, got {raw!r}"
        proc = subprocess.run([sys.executable, "-m", "glocal_env.cli", *args[1:]], cwd=scratch, env=_env(),
                              capture_output=True, text=True, timeout=600, check=False)
        assert proc.returncode == 0, f"{block.id}: `{line}` failed:\n{proc.stderr[-3000:]}"


def test_there_are_blocks_and_the_parser_reads_directives():
    assert len(PYTHON) >= 4 and SHELL
    text = ("<!-- readme-test: skip needs a GPU -->\n```python\nx = 1\n```\n\n"
            "<!-- readme-test: run -->\n<!-- readme-test: replace 150 -> 20 -->\n```bash\nglocal plan --tasks 150\n```\n")
    skip, run = parse_readme(text)
    assert skip.skip == "needs a GPU" and skip.code == "x = 1\n"
    assert run.run and run.text() == "glocal plan --tasks 20\n"
    with pytest.raises(AssertionError, match="needs a reason"):
        parse_readme("<!-- readme-test: skip -->\n```python\n```\n")
    with pytest.raises(AssertionError, match="unknown directive"):
        parse_readme("<!-- readme-test: maybe -->\n```python\n```\n")


def test_ci_runs_the_quick_start_then_the_linter_then_the_tests():
    """.ci/run installs as the README's quick start says, runs `ruff check .`, then the suite."""
    ci = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()
          if line.strip() and not line.lstrip().startswith("#")]
    quick = next(b for b in BLOCKS if b.lang == "bash")  # the quick start: install + main job, then the tests
    install, tests = [line for line in quick.code.splitlines() if line.strip()]
    assert "pip install" in install and tests == "python -m pytest"
    pip = next(line for line in ci if line.startswith("pip install"))
    assert pip in install  # the same install command
    assert ci.index("ruff check .") < ci.index("python -m pytest")
