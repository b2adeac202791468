"""Figure titles say which run of a spec they show: the `--set` overrides the result file
records (the N = 40 member of a family is not titled like the default N = 3) and the spec's
path relative to the current folder when the spec lies below it (not an absolute path
that names the machine's folders).

The titles are read from the figure objects before they are written (run plots) and from
the axes of the first animation frame; the expected texts are written out by hand.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from cdyn.engine.figures import animate, run_plots
from cdyn.engine.figures._common import load_run, read_png_text, shown_path
from tests.helpers import SPECS, cli_ok

CHAIN = SPECS / "families" / "chain.yaml"


@pytest.fixture(scope="module")
def family(tmp_path_factory) -> Path:
    """A copy of the chain under FOLDER/specs/, run at N = 2 and N = 4 into FOLDER."""
    folder = tmp_path_factory.mktemp("titles")
    (folder / "specs").mkdir()
    spec = folder / "specs" / "chain.yaml"
    shutil.copy(CHAIN, spec)
    for n in (2, 4):
        cli_ok("run", spec, "--set", f"N={n}", "--t-end", "0.1", "-o", folder / f"n{n}.h5",
               "-q", "--backend", "python")
    return folder


@pytest.fixture
def texts(monkeypatch):
    """Every text of the title block of the next run figure saved."""
    seen: list[str] = []
    real = run_plots.save_figure

    def capture(fig, *args, **kwargs):
        for sub in fig.subfigs[:1]:
            seen.extend(t.get_text() for t in sub.texts)
        return real(fig, *args, **kwargs)

    monkeypatch.setattr(run_plots, "save_figure", capture)
    return seen


def test_title_shows_the_overrides_and_the_path_below_the_current_folder(family, texts,
                                                                         monkeypatch):
    monkeypatch.chdir(family)
    cli_ok("plot", "n4.h5", "-o", "n4.png")
    head = texts[0]
    assert head == "chain   (specs/chain.yaml; --set N=4)", head
    assert str(family) not in head
    meta = json.loads(read_png_text(family / "n4.png")["cdyn"])
    assert meta["title"] == head
    assert "specs/chain.yaml --set N=4 (cdyn run" in meta["sources"][0]


def test_overlaid_members_of_a_family_each_name_their_overrides(family, texts, monkeypatch):
    monkeypatch.chdir(family)
    cli_ok("plot", "n2.h5", "n4.h5", "-o", "both.png")
    assert texts[0] == "chain: 2 runs overlaid   (specs/chain.yaml)"
    lines = [t for t in texts[1:] if "status ok" in t]
    assert len(lines) == 2
    assert "--set N=2; status ok" in lines[0] and "--set N=4; status ok" in lines[1]


def test_a_spec_outside_the_current_folder_keeps_its_recorded_path(family, tmp_path,
                                                                   monkeypatch):
    monkeypatch.chdir(tmp_path)
    run = load_run(family / "n4.h5", "test")
    assert run.spec_source == str((family / "specs" / "chain.yaml").resolve())
    assert shown_path(run.spec_source) == run.spec_source
    monkeypatch.chdir(family / "specs")
    assert shown_path(run.spec_source) == "chain.yaml"


def test_animation_title_shows_the_overrides(family, tmp_path, monkeypatch):
    figures = []
    real = animate.new_figure
    monkeypatch.setattr(animate, "new_figure",
                        lambda *a, **k: figures.append(real(*a, **k)) or figures[-1])
    cli_ok("animate", family / "n4.h5", "-o", tmp_path / "n4.gif", "--points", "x1,y1",
           "--fps", "10")
    assert figures[0].axes[0].get_title() == "chain --set N=4 (real time)"
