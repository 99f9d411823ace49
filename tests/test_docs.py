"""The docs as written: the README's set-up, links that resolve, and every command and snippet run.

Every fenced block of README.md, CONTRIBUTING.md, docs/*.md and cosim/README.md is checked by its
kind: ``sh`` commands run in a temporary folder (the checkout's folders linked into it, the
session's build folder), ``python`` snippets run (``>>>`` ones as doctests, the others as a
script), ``yaml`` snippets parse (and one that names a file of the checkout in its first line
agrees with that file). A block that cannot run as written says so in the doc's source, just
before it, with its reason::

    <!-- docs-test: skip: REASON -->      not run (REASON is required)
    <!-- docs-test: slow -->              run only with the slow tests
    <!-- docs-test: help -->              placeholders: each command's subcommand and options
                                          checked against its --help
    <!-- docs-test: after-install -->     a leading `pip install ... &&` is the environment's own
    <!-- docs-test: slow, after-install -->  marks combine

Inline commands in the prose (`` `slungload SUB --opt ...` ``) are checked against ``--help``.
"""

from __future__ import annotations

import contextlib
import doctest
import io
import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]
CODE_PAGES = [*PAGES, ROOT / "cosim" / "README.md"]
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"(?:<!--\s*docs-test:\s*(?P<mark>[^>]*?)\s*-->\s*\n)?```(?P<lang>[a-z]*)\n(?P<body>.*?)```", re.S)
MARKS = ("skip", "slow", "help", "after-install")
#: A command of a block that runs longer than this is wrong (or belongs behind ``slow``).
TIMEOUT_S = 600


@dataclass(frozen=True)
class Block:
    page: Path
    line: int
    lang: str
    body: str
    mark: str

    @property
    def id(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}:{self.lang or 'text'}"


def _blocks() -> list[Block]:
    out = []
    for page in CODE_PAGES:
        text = page.read_text()
        for m in FENCE.finditer(text):
            line = text.count("\n", 0, m.start("lang")) + 1
            out.append(Block(page, line, m["lang"], m["body"], (m["mark"] or "").strip()))
    return out


BLOCKS = _blocks()


def _commands(body: str) -> list[str]:
    """The commands of an ``sh`` block: one a line, comments and blank lines left out."""
    lines = (re.split(r"\s+#\s", line, maxsplit=1)[0].strip() for line in body.splitlines())
    return [line for line in lines if line and not line.startswith("#")]


def _sandbox(tmp_path: Path) -> Path:
    """A folder holding links to the checkout's folders and files: relative paths of the docs
    resolve as in the checkout, and what a command writes stays in the temporary folder."""
    for item in ROOT.iterdir():
        if item.name not in (".git", ".venv", "out", "build") and not item.name.startswith("."):
            (tmp_path / item.name).symlink_to(item)
    (tmp_path / ".ci").symlink_to(ROOT / ".ci")
    return tmp_path


def _run(command: str, cwd: Path, build_dir: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "SLUNGLOAD_BUILD_DIR": str(build_dir), "MPLBACKEND": "Agg"}
    bindir = str(Path(sys.executable).parent)
    env["PATH"] = bindir + os.pathsep + env.get("PATH", "")
    return subprocess.run(
        command, shell=True, cwd=cwd, env=env, capture_output=True, text=True, timeout=TIMEOUT_S, check=False
    )


_HELP: dict[str, str] = {}


def _help(sub: str) -> str:
    """``slungload SUB --help`` (the whole parser's for ``SUB == ""``), from the engine's CLI."""
    from cosim.run import cli

    if sub not in _HELP:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf), pytest.raises(SystemExit):
            cli.main([sub, "--help"] if sub else ["--help"])
        _HELP[sub] = buf.getvalue()
    return _HELP[sub]


def _check_against_help(command: str) -> None:
    words = command.split()
    assert words[0] == "slungload", command
    sub = next((w for w in words[1:] if not w.startswith("-")), "") if len(words) > 1 else ""
    if sub and sub not in _help(""):
        pytest.fail(f"`{command}`: no subcommand '{sub}' in slungload --help")
    text = _help(sub) if sub and not words[1].startswith("-") else _help("")
    for opt in (w.split("=")[0] for w in words[1:] if w.startswith("--")):
        assert opt in text, f"`{command}`: option {opt} is not in `slungload {sub} --help`"


def _marked(block: Block) -> tuple[set[str], str]:
    """The block's marks and, for ``skip``, its reason (``skip: REASON``; else marks joined by commas)."""
    if block.mark.startswith("skip"):
        reason = block.mark.partition(":")[2].strip()
        if not reason:
            pytest.fail(f"{block.id}: a skipped block says why (<!-- docs-test: skip: REASON -->)")
        return {"skip"}, reason
    marks = {m.strip() for m in block.mark.split(",") if m.strip()}
    if marks - set(MARKS):
        pytest.fail(f"{block.id}: unknown docs-test mark '{block.mark}' (one of {', '.join(MARKS)})")
    return marks, ""


def _params(langs: tuple[str, ...]) -> list:
    out = []
    for b in BLOCKS:
        if b.lang not in langs:
            continue
        marks = [pytest.mark.slow] if "slow" in b.mark.split(":")[0].split(",") else []
        out.append(pytest.param(b, id=b.id, marks=marks))
    return out


@pytest.mark.parametrize("block", _params(("sh",)))
def test_shell_commands_run_as_written(block, tmp_path, build_dir, fmus):
    marks, reason = _marked(block)
    if "skip" in marks:
        pytest.skip(f"marked in the doc: {reason}")
    sandbox = _sandbox(tmp_path)
    for command in _commands(block.body):
        if "help" in marks:
            _check_against_help(command)
            continue
        if "after-install" in marks:
            command = re.sub(r"^pip install [^&]*&&\s*", "", command)
        done = _run(command, sandbox, build_dir)
        assert done.returncode == 0, f"{block.id}: `{command}` exited {done.returncode}\n{done.stdout}\n{done.stderr}"


@pytest.mark.parametrize("block", _params(("python",)))
def test_python_snippets_run_as_written(block, tmp_path, build_dir, fmus):
    marks, reason = _marked(block)
    if "skip" in marks:
        pytest.skip(f"marked in the doc: {reason}")
    if ">>>" in block.body:
        test = doctest.DocTestParser().get_doctest(block.body, {}, block.id, str(block.page), block.line)
        runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        out = io.StringIO()
        cwd = Path.cwd()
        try:
            os.chdir(tmp_path)  # noqa: the snippet's relative paths land in the temporary folder
            runner.run(test, out=out.write)
        finally:
            os.chdir(cwd)
        assert runner.failures == 0, out.getvalue()
        return
    script = _sandbox(tmp_path) / "snippet.py"
    script.write_text(block.body)
    done = _run(f"{shlex.quote(sys.executable)} snippet.py", tmp_path, build_dir)
    assert done.returncode == 0, f"{block.id}: exited {done.returncode}\n{done.stdout}\n{done.stderr}"


@pytest.mark.parametrize("block", _params(("yaml",)))
def test_yaml_snippets_parse_and_agree_with_the_file_they_name(block):
    marks, reason = _marked(block)
    if "skip" in marks:
        pytest.skip(f"marked in the doc: {reason}")
    data = yaml.safe_load(block.body)
    assert isinstance(data, dict), f"{block.id}: a YAML snippet is a mapping"
    first = block.body.splitlines()[0]
    named = re.match(r"#\s*(\S+\.ya?ml)\b", first)
    if named and (ROOT / named[1]).is_file():
        full = yaml.safe_load((ROOT / named[1]).read_text())
        stale = {k: (v, full.get(k)) for k, v in data.items() if full.get(k) != v}
        assert not stale, f"{block.id} shows {named[1]} but differs from it (doc, file): {stale}"


INLINE = sorted(
    {
        (page.relative_to(ROOT).as_posix(), m)
        for page in CODE_PAGES
        for m in re.findall(r"`(slungload(?: [^`]*)?)`", page.read_text())
    }
)


@pytest.mark.parametrize("command", [pytest.param(c, id=f"{p}:{c}") for p, c in INLINE])
def test_inline_commands_name_real_subcommands_and_options(command):
    _check_against_help(command)


def test_every_code_block_is_checked_or_says_why_not():
    """A fenced block is sh, python or yaml (run or parsed above), or text: output, a tree, C."""
    unknown = [b.id for b in BLOCKS if b.lang not in ("sh", "python", "yaml", "", "c", "text")]
    assert not unknown, f"blocks of a kind the docs test does not check: {unknown}"
    untagged_commands = [
        b.id
        for b in BLOCKS
        if b.lang == "" and re.match(r"\s*(slungload|python|pip|bash|\.ci/)\b", b.body) and not b.mark
    ]
    assert not untagged_commands, f"commands in a block without a language (make it ```sh): {untagged_commands}"


# -- the README as front page -----------------------------------------------------------------


def _setup_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    section = text.split("\n## Set-up", 1)[1].split("\n## ", 1)[0]
    return [block.strip() for block in re.findall(r"```sh\n(.*?)```", section, re.S)]


def test_the_readme_gives_exactly_two_setup_commands():
    commands = _setup_commands()
    assert len(commands) == 2, commands
    assert all("\n" not in c for c in commands), "each set-up command is one line"
    assert commands[0].startswith("pip install . && slungload run")  # install, then the main job
    assert "python -m pytest" in commands[1]


def test_ci_runs_the_readmes_test_command():
    ci = (ROOT / ".ci" / "run").read_text()
    install, _, test = _setup_commands()[1].partition(" && ")
    assert install in ci and test in ci, "edit .ci/run and the README's test command together"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    missing = [
        target
        for target in LINK.findall(page.read_text())
        if not re.match(r"[a-z]+:", target) and not (page.parent / target.split("#")[0]).exists()
    ]
    assert not missing, f"{page.relative_to(ROOT)} links to missing files: {missing}"


def test_every_docs_page_is_linked_from_the_readme():
    readme = (ROOT / "README.md").read_text()
    unlinked = [p.name for p in (ROOT / "docs").glob("*.md") if f"(docs/{p.name})" not in readme]
    assert not unlinked, f"docs pages the README does not link: {unlinked}"


def test_the_readmes_picture_is_a_small_png():
    targets = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", (ROOT / "README.md").read_text())
    assert targets, "the README shows a picture"
    for target in targets:
        data = (ROOT / target).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) < 100_000, target
