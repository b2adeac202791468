"""The user docs stay true: every ``cdyn`` command and every Python snippet of the
tutorial, the spec reference and the README's tour is run, as written.

Conventions of the docs (docs/tutorial.md says them to its readers by example):

- a ```yaml block whose first line is ``# file: NAME`` is a file the reader creates; all
  of a document's files are written first, into one temporary folder per document;
- a ```sh block holds commands, one per line (``\\`` continues a line). Lines starting
  with ``cdyn `` are run with this environment's cdyn, in that folder; a trailing
  ``# exit N`` is the documented exit code (else 0). ``make`` lines (the README's two
  commands) are not run here; any other command fails the test, so a doc cannot show
  one that is never checked;
- a ```python block is run as a script in a fresh interpreter in that folder (exit 0);
- ```text blocks (shown output) and other languages are not run.

Each runnable block is one test, run in document order in the document's folder, so a
block may use what an earlier one wrote (the tutorial's plots read its runs).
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

ROOT = Path(__file__).resolve().parents[2]
#: The documents whose commands are run, and the folder their files must match (the
#: tutorial's specs ship in specs/tutorial/), if any.
DOCUMENTS = {"docs/tutorial.md": "specs/tutorial", "docs/spec-reference.md": None,
             "README.md": None}
#: Longest run of one command or snippet (s); the docs use short t_end.
STEP_TIMEOUT_S = 300
FENCE = re.compile(r"^```([A-Za-z0-9_-]*)[^\n]*\n(.*?)^```[ \t]*$", re.M | re.S)
FILE_MARK = re.compile(r"^#\s*file:\s*(\S+)\s*$")
EXIT_MARK = re.compile(r"#\s*exit\s+(\d+)\s*$")
CDYN = Path(sys.executable).parent / "cdyn"


@dataclass
class Section:
    title: str
    blocks: list[tuple[str, str]] = field(default_factory=list)  # (language, text)


def sections(path: Path) -> list[Section]:
    """The document's ``## `` sections (the text before the first is one too) with
    their fenced blocks, in order."""
    text = path.read_text()
    out = [Section("(top)")]
    heads = [(m.start(), m.group(1)) for m in re.finditer(r"^## (.+)$", text, re.M)]
    for match in FENCE.finditer(text):
        title = next((t for pos, t in reversed(heads) if pos < match.start()), "(top)")
        if out[-1].title != title:
            out.append(Section(title))
        out[-1].blocks.append((match.group(1).lower(), match.group(2)))
    return [s for s in out if s.blocks]


def files(path: Path) -> dict[str, str]:
    """The ``# file: NAME`` blocks of a document: name -> text."""
    found = {}
    for section in sections(path):
        for lang, body in section.blocks:
            first = body.split("\n", 1)[0]
            if lang in ("yaml", "yml") and (m := FILE_MARK.match(first)):
                found[m.group(1)] = body.split("\n", 1)[1] if "\n" in body else ""
    return found


def commands(body: str) -> list[tuple[str, int]]:
    """The command lines of a sh block (continuations joined) with their exit codes."""
    lines, current = [], ""
    for raw in body.splitlines():
        current += raw.rstrip()
        if current.endswith("\\"):
            current = current[:-1] + " "
            continue
        if current.strip() and not current.lstrip().startswith("#"):
            lines.append(current.strip())
        current = ""
    out = []
    for line in lines:
        m = EXIT_MARK.search(line)
        out.append((line, int(m.group(1)) if m else 0))
    return out


def _run(argv: list[str], folder: Path, what: str, expected: int) -> None:
    env = {**os.environ, "MPLBACKEND": "Agg", "COLUMNS": "100"}
    done = subprocess.run(argv, cwd=folder, capture_output=True, text=True,
                          timeout=STEP_TIMEOUT_S, env=env)
    assert done.returncode == expected, (
        f"{what}\nexit {done.returncode}, documented {expected}\n--- stdout\n"
        f"{done.stdout[-3000:]}\n--- stderr\n{done.stderr[-3000:]}")


def run_block(lang: str, body: str, folder: Path) -> None:
    if lang in ("sh", "bash", "shell", "console"):
        for line, expected in commands(body):
            argv = shlex.split(line, comments=True)
            if argv[0] == "make":
                continue
            assert argv[0] == "cdyn", f"a doc shows a command the suite cannot run: {line}"
            _run([str(CDYN), *argv[1:]], folder, line, expected)
    elif lang in ("python", "py"):
        _run([sys.executable, "-c", body], folder, "python snippet:\n" + body, 0)


RUNNABLE = ("sh", "bash", "shell", "console", "python", "py")
#: One test per runnable block, in document order: (document, section, block index).
CASES = [(doc, s.title, j) for doc in DOCUMENTS for s in sections(ROOT / doc)
         for j, (lang, _) in enumerate(s.blocks) if lang in RUNNABLE]


@pytest.fixture(scope="module")
def folders(tmp_path_factory) -> dict[str, Path]:
    """One folder per document, holding its files (and, for the README, the repository's
    specs/ folder, which its tour runs)."""
    out = {}
    for doc in DOCUMENTS:
        folder = tmp_path_factory.mktemp(Path(doc).stem.replace(".", "_"))
        for name, text in files(ROOT / doc).items():
            (folder / name).write_text(text)
        (folder / "specs").symlink_to(ROOT / "specs")
        out[doc] = folder
    return out


@pytest.mark.parametrize(("doc", "title", "block"), CASES,
                         ids=[f"{Path(d).stem}:{t[:24]}:{j}" for d, t, j in CASES])
def test_block_runs_as_written(doc, title, block, folders):
    section = next(s for s in sections(ROOT / doc) if s.title == title)
    run_block(*section.blocks[block], folders[doc])


@pytest.mark.parametrize("doc", [d for d, folder in DOCUMENTS.items() if folder])
def test_shipped_specs_are_the_documented_ones(doc):
    """The tutorial's files are in the repository too (a reader may copy them)."""
    shipped = ROOT / DOCUMENTS[doc]
    documented = files(ROOT / doc)
    assert documented, f"{doc} creates no file"
    for name, text in documented.items():
        if name == "broken.yaml":  # the deliberate mistake is not shipped
            continue
        assert (shipped / name).read_text() == text, f"{shipped / name} differs from {doc}"


def test_readme_is_short_and_keeps_its_two_commands():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 200
    head = "\n".join(text.splitlines()[:12])
    assert "make run" in head and "make test" in head


def test_the_parser_finds_what_it_must_run():
    """A guard against a parser that silently runs nothing."""
    tutorial = sections(ROOT / "docs/tutorial.md")
    langs = [lang for s in tutorial for lang, _ in s.blocks]
    assert langs.count("python") >= 4 and langs.count("sh") >= 5
    assert commands("cdyn check a.yaml   # exit 2\ncdyn run \\\n  a.yaml\n") == [
        ("cdyn check a.yaml   # exit 2", 2), ("cdyn run    a.yaml", 0)]
