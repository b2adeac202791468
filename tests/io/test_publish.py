"""The one atomic publish step every writer uses: a failed or interrupted write leaves no
temporary and keeps the earlier file, each failure is one message naming the file and the
reason, a killed writer's temporary is cleaned up by the next writer, and every writer's
file (HDF5, text, figure, index, GIF) gets the mode the umask allows.
"""

from __future__ import annotations

import os
import stat
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cdyn.engine.errors import UsageError
from cdyn.engine.io.publish import TMP_PREFIX, Publication, publishing


def temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(TMP_PREFIX))


def test_block_publishes_its_temporary_under_the_final_name(tmp_path):
    out = tmp_path / "sub" / "a.txt"  # the folder is created
    with publishing(out, ".txt") as tmp:
        assert tmp.parent == out.parent and tmp.name.startswith(f"{TMP_PREFIX}a.txt.")
        assert tmp.suffix == ".txt" and not out.exists()
        tmp.write_text("new\n")
    assert out.read_text() == "new\n" and temporaries(out.parent) == []


def test_os_error_in_the_block_is_one_message_and_keeps_the_earlier_file(tmp_path):
    out = tmp_path / "a.txt"
    out.write_text("old\n")
    with pytest.raises(UsageError) as info, publishing(out) as tmp:
        tmp.write_text("half")
        raise OSError(28, "No space left on device")
    assert str(info.value) == f"cannot write {out}: No space left on device (the earlier " \
        f"{out} is kept)"
    assert out.read_text() == "old\n" and temporaries(tmp_path) == []


def test_first_write_failing_says_no_earlier_file(tmp_path):
    out = tmp_path / "a.txt"
    with pytest.raises(UsageError) as info, publishing(out):
        raise OSError(5, "Input/output error")
    assert str(info.value) == f"cannot write {out}: Input/output error"
    assert not out.exists() and temporaries(tmp_path) == []


def test_folder_that_cannot_exist_is_one_message(tmp_path):
    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "a.txt"
    with pytest.raises(UsageError, match=f"^cannot write {out}: File exists$"):
        with publishing(out):
            pass


def test_interrupt_in_the_block_passes_through_and_removes_the_temporary(tmp_path):
    out = tmp_path / "a.h5"
    out.write_bytes(b"old")
    with pytest.raises(KeyboardInterrupt), publishing(out, ".h5") as tmp:
        tmp.write_bytes(b"new")
        raise KeyboardInterrupt
    assert out.read_bytes() == b"old" and temporaries(tmp_path) == []


def test_discarded_publication_leaves_nothing(tmp_path):
    pub = Publication(tmp_path / "m.gif", ".gif")
    pub.tmp.write_bytes(b"frames")
    pub.discard()
    pub.discard()  # twice is harmless
    assert list(tmp_path.iterdir()) == []


def test_killed_writers_temporary_is_removed_a_live_ones_kept(tmp_path):
    out = tmp_path / "a.txt"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True, check=True)
    stray = tmp_path / f"{TMP_PREFIX}a.txt.{int(dead.stdout)}.abc.tmp"
    stray.write_text("left by kill -9")
    live = tmp_path / f"{TMP_PREFIX}a.txt.{os.getppid()}.def.tmp"  # our parent: alive
    live.write_text("being written")
    with publishing(out) as tmp:
        tmp.write_text("x")
    assert not stray.exists() and live.exists()


@pytest.mark.parametrize("umask, mode", [(0o022, 0o644), (0o077, 0o600)])
def test_every_writer_publishes_with_the_umask_mode(tmp_path, umask, mode):
    from cdyn.engine.figures._common import new_figure
    from cdyn.engine.figures.movie_files import MovieFile
    from cdyn.engine.figures.output import save_figure
    from cdyn.engine.figures.paper.index import index
    from cdyn.engine.io.hdf5 import write_atomic, write_text_atomic

    old = os.umask(umask)
    try:
        write_atomic(tmp_path / "a.h5", lambda f: f.create_dataset("x", data=[1.0]))
        write_text_atomic(tmp_path / "a.txt", "text\n")
        fig = new_figure()
        fig.add_subplot().plot([0, 1])
        save_figure(fig, tmp_path / "a.png", "test", {"title": "t"})
        index([tmp_path / "a.png"], tmp_path / "index.md", {})
        movie = MovieFile(tmp_path / "a.gif", 10, "animate")
        for shade in (0, 255):
            movie.add(np.full((8, 8, 4), shade, dtype=np.uint8))
        movie.close()
    finally:
        os.umask(old)
    for name in ("a.h5", "a.txt", "a.png", "index.md", "a.gif"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == mode, name
    assert temporaries(tmp_path) == []


def test_figure_write_failure_names_the_file(tmp_path):
    from cdyn.engine.figures._common import new_figure
    from cdyn.engine.figures.output import save_figure

    (tmp_path / "file").write_text("")
    out = tmp_path / "file" / "a.png"
    fig = new_figure()
    with pytest.raises(UsageError, match=f"^cannot write {out}: File exists$"):
        save_figure(fig, out, "test", {"title": "t"})
