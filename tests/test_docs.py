"""The docs' code blocks against the code: every ``xembody ...`` command line in a shell block of
README.md or docs/*.md parses with the real command-line parser, and every python block
compiles. Blocks after a ``<!-- runnable -->`` line are also run, each command in a fresh
temporary directory (only cheap commands are marked: the long experiments the docs show are
parsed, not run, since each takes minutes to an hour of CPU)."""

from __future__ import annotations

import contextlib
import io
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from xembody.cli import build_parser
from xembody.results.render import GENERATED, RESULTS_PAGE, doc_pages

REPO = Path(__file__).resolve().parents[1]
SHELL = {"bash", "sh", "shell", "console"}
RUNNABLE = "<!-- runnable -->"
_FENCE = re.compile(r"^```(\w*)\s*$")
_SEPARATORS = {"&&", "||", ";", "|", "&"}


@dataclass(frozen=True)
class Block:
    page: str
    line: int
    lang: str
    code: str
    runnable: bool

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"


def _blocks() -> list[Block]:
    blocks = []
    for page in [*doc_pages(REPO), RESULTS_PAGE]:
        lines = (REPO / page).read_text().splitlines()
        i = 0
        while i < len(lines):
            m = _FENCE.match(lines[i].strip())
            if m is None:
                i += 1
                continue
            start, lang = i, m.group(1)
            i += 1
            body = []
            while i < len(lines) and lines[i].strip() != "```":
                body.append(lines[i])
                i += 1
            runnable = start > 0 and lines[start - 1].strip() == RUNNABLE
            indent = min((len(b) - len(b.lstrip()) for b in body if b.strip()), default=0)
            code = "\n".join(b[indent:] for b in body)
            blocks.append(Block(str(page), start + 1, lang, code, runnable))
            i += 1
    return blocks


def xembody_commands(code: str) -> list[list[str]]:
    """The argument lists of every ``xembody`` command in a shell snippet (continuation lines
    joined, comments dropped, split at ``&&``, ``;``, ``|``; leading ``VAR=value`` skipped)."""
    commands = []
    for line in code.replace("\\\n", " ").splitlines():
        lexer = shlex.shlex(line, posix=True, punctuation_chars=True)
        lexer.whitespace_split = True
        lexer.commenters = "#"
        try:
            tokens = list(lexer)
        except ValueError as exc:  # an unbalanced quote
            raise AssertionError(f"cannot split {line!r}: {exc}") from None
        current: list[str] = []
        for token in [*tokens, ";"]:
            if token in _SEPARATORS:
                while current and re.match(r"^[A-Za-z_][A-Za-z0-9_]*=", current[0]):
                    current.pop(0)
                if current and Path(current[0]).name == "xembody":
                    commands.append(current[1:])
                elif current[:3] == ["python", "-m", "xembody"]:
                    commands.append(current[3:])
                current = []
            else:
                current.append(token)
    return commands


BLOCKS = _blocks()
SHELL_BLOCKS = [b for b in BLOCKS if b.lang in SHELL]
PYTHON_BLOCKS = [b for b in BLOCKS if b.lang == "python"]


def test_docs_have_code_blocks() -> None:
    commands = [c for b in SHELL_BLOCKS for c in xembody_commands(b.code)]
    assert len(commands) >= 10 and PYTHON_BLOCKS


@pytest.mark.parametrize("block", SHELL_BLOCKS, ids=lambda b: b.where)
def test_xembody_commands_parse(block: Block) -> None:
    parser = build_parser()
    for argv in xembody_commands(block.code):
        err = io.StringIO()
        try:
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                parser.parse_args(argv)
        except SystemExit as exc:
            if exc.code != 0:  # --help / --version exit 0
                pytest.fail(
                    f"{block.where}: `xembody {shlex.join(argv)}` does not parse: "
                    f"{err.getvalue().strip().splitlines()[-1]}"
                )


@pytest.mark.parametrize("block", PYTHON_BLOCKS, ids=lambda b: b.where)
def test_python_blocks_compile(block: Block) -> None:
    try:
        compile(block.code, block.where, "exec")
    except SyntaxError as exc:
        pytest.fail(f"{block.where}: {exc}")


@pytest.mark.parametrize("block", [b for b in BLOCKS if b.runnable], ids=lambda b: b.where)
def test_runnable_blocks_run(block: Block, tmp_path: Path) -> None:
    env = {**os.environ, "XEMBODY_REGISTRY": str(tmp_path / "registry.json")}
    bin_dir = str(Path(sys.executable).parent)
    env["PATH"] = bin_dir + os.pathsep + env.get("PATH", "")
    if block.lang == "python":
        argv = [sys.executable, "-c", block.code]
    else:
        argv = ["bash", "-euo", "pipefail", "-c", block.code]
    done = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{block.where}:\n{done.stdout[-2000:]}\n{done.stderr[-2000:]}"


def _sentences(text: str) -> set[str]:
    """The prose sentences of a page of at least 80 characters (code blocks and tables aside,
    whitespace folded)."""
    prose = []
    in_fence = False
    for line in text.splitlines():
        if line.strip().startswith("```"):
            in_fence = not in_fence
        elif not in_fence and not line.lstrip().startswith("|"):
            prose.append(line.strip().lstrip("-*> ").strip())
    joined = re.sub(r"\s+", " ", " ".join(prose))
    return {s for s in re.split(r"(?<=[.!?:;])\s", joined) if len(s) >= 80}


def test_no_passage_on_two_pages() -> None:
    """Each topic lives on one page: no sentence of 80 characters or more is on two pages."""
    seen: dict[str, str] = {}
    repeated = []
    for page in doc_pages(REPO):
        for sentence in _sentences((REPO / page).read_text()):
            if sentence in seen and seen[sentence] != str(page):
                repeated.append(f"{seen[sentence]} and {page}: {sentence[:100]}...")
            seen.setdefault(sentence, str(page))
    assert not repeated, "\n".join(repeated)


#: a repository path: a file with an extension, or a directory written with its trailing slash
_PATH = re.compile(
    r"(?<![\w./-])((?:xembody|tools|tests|benchmarks|docs)/[\w./-]*?"
    r"(?:\.(?:py|md|json|sh|toml|txt|urdf)\b|/(?![\w.-])))"
)


def test_paths_in_docs_exist() -> None:
    """Every repository path a page names (``xembody/...``, ``tools/...``, ``tests/...``,
    ``benchmarks/...``, ``docs/...``: files with their extension, directories with a trailing
    slash) exists, so a moved module cannot leave the docs behind (docs/cli.md is generated)."""
    missing = []
    for page in doc_pages(REPO):
        for n, line in enumerate((REPO / page).read_text().splitlines(), 1):
            for m in _PATH.finditer(line):
                path = m.group(1)
                if not (REPO / path).exists() and Path(path) not in GENERATED:
                    missing.append(f"{page}:{n}: {path}")
    assert not missing, "\n".join(missing)
