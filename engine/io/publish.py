"""Publishing a file atomically: the one write step every cdyn writer goes through.

A file is written under a temporary name in its destination folder (``.cdyn-tmp-<name>.
<pid>.<random><suffix>``), fsynced, given the mode the umask allows
(:mod:`.permissions`: ``mkstemp``'s 0600 would survive the rename) and ``os.replace``-d
onto the final name; the folder is fsynced so that the rename survives a crash. A reader
never sees half a file under the final name, a failed or interrupted write leaves no
temporary and never destroys an earlier file, and the final name is never opened for
writing (h5py's open-'w' and ``open(path, "w")`` truncate a file another process reads).

A final name that is a symbolic link is written through: the file the link points to is
replaced (atomically, as any other) and the link stays a link (``os.replace`` onto the
link itself would have turned it into a regular file, silently). A final name that is a
folder is refused before anything is written.

The writer's pid is part of the temporary's name, so a later writer of the same name
removes a temporary left by a writer that was killed (kill -9: no ``finally`` ran) and
leaves one that a live process is still writing.

Every failure is one :class:`~cdyn.engine.errors.UsageError`: ``cannot write PATH:
REASON``, plus ``(the earlier PATH is kept)`` when a file of that name is there.
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterator
from pathlib import Path

from cdyn.engine.errors import UsageError
from cdyn.engine.io.permissions import set_publish_mode

#: The prefix of every temporary cdyn writes (stray ones are found by it).
TMP_PREFIX = ".cdyn-tmp-"


def tmp_prefix(path: Path) -> str:
    """The name prefix of this process's temporaries for ``path``."""
    return f"{TMP_PREFIX}{Path(path).name}.{os.getpid()}."


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_stray_temporaries(path: Path) -> list[Path]:
    """Remove the temporaries of earlier writers of ``path`` that were killed (their pid
    is gone); returns the removed paths."""
    path = Path(path)
    removed = []
    prefix = f"{TMP_PREFIX}{path.name}."
    try:
        candidates = [p for p in _folder(path).iterdir() if p.name.startswith(prefix)]
    except OSError:
        return removed
    for candidate in candidates:
        pid_text = candidate.name[len(prefix):].split(".", 1)[0]
        if pid_text.isdigit() and int(pid_text) != os.getpid() and not _pid_alive(int(pid_text)):
            with contextlib.suppress(OSError):
                candidate.unlink()
                removed.append(candidate)
    return removed


def reason(exc: OSError) -> str:
    """One line for an I/O error. h5py's OSError has no errno and a multi-line HDF5 trace
    (disk full: "Unable to extend file properly, errno = 28, ..."): the errno is taken from
    the text and named by the OS."""
    text = str(exc)
    found = re.findall(r"errno = (\d+)", text)
    if found:  # the last errno is the system call's
        return os.strerror(int(found[-1]))
    if exc.strerror and "\n" not in exc.strerror:
        return exc.strerror
    return text.splitlines()[0] if text else type(exc).__name__


def fsync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (best effort: some file systems refuse it)."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _folder(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def write_error(path: Path, exc: OSError) -> UsageError:
    """The one message of a failed publication of ``path``."""
    kept = f" (the earlier {path} is kept)" if Path(path).exists() else ""
    return UsageError(f"cannot write {path}: {reason(exc)}{kept}")


class Publication:
    """One file being published: write :attr:`tmp`, then :meth:`commit` or
    :meth:`discard`. :func:`publishing` is the same as a ``with`` block; this class is for
    a writer whose file stays open across calls (a movie's frames).

    Parameters
    ----------
    path : Path
        The final name.
    suffix : str
        The temporary's extension (``.h5``, ``.png``): some writers choose the format by it.

    Attributes
    ----------
    tmp : Path
        The temporary file, created empty (mode 0600 until the commit).

    Raises
    ------
    UsageError
        The folder cannot be created or written.
    """

    def __init__(self, path: Path, suffix: str = ""):
        self.path = Path(path)
        if self.path.is_symlink():  # write through the link: its target is replaced
            self.path = Path(os.path.realpath(self.path))
        if self.path.is_dir():
            raise UsageError(f"cannot write {path}: it is a folder (give a file name)")
        self.folder = _folder(self.path)
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            clean_stray_temporaries(self.path)
            fd, tmp = tempfile.mkstemp(prefix=tmp_prefix(self.path), suffix=suffix,
                                       dir=self.folder)
        except OSError as exc:
            raise write_error(self.path, exc) from None
        os.close(fd)
        self.tmp = Path(tmp)
        self.done = False

    def commit(self) -> None:
        """fsync the temporary, give it the published mode, rename it onto the final name
        and fsync the folder.

        Raises
        ------
        UsageError
            Any of it failed (the temporary is removed, an earlier file kept).
        """
        try:
            with open(self.tmp, "rb+") as handle:
                os.fsync(handle.fileno())
                set_publish_mode(handle.fileno())  # mkstemp's 0600 would survive the rename
            os.replace(self.tmp, self.path)
        except OSError as exc:
            self.discard()
            raise write_error(self.path, exc) from None
        except BaseException:
            self.discard()
            raise
        self.done = True
        fsync_dir(self.folder)

    def discard(self) -> None:
        """Remove the temporary (nothing is published)."""
        if not self.done:
            with contextlib.suppress(OSError):
                os.unlink(self.tmp)
            self.done = True


@contextlib.contextmanager
def publishing(path: Path, suffix: str = "") -> Iterator[Path]:
    """Publish ``path`` atomically: the block writes the yielded temporary path, which is
    renamed onto ``path`` when the block ends normally.

    Parameters
    ----------
    path : Path
        The final name.
    suffix : str
        The temporary's extension.

    Yields
    ------
    Path
        The temporary file (exists, empty): open it by name, close it before the block
        ends.

    Raises
    ------
    UsageError
        The folder, the temporary or the rename failed, or the block raised ``OSError``
        (``cannot write PATH: REASON``). Any other exception of the block (an interrupt,
        a bad-input error) passes through unchanged. The temporary is gone either way.
    """
    publication = Publication(path, suffix)
    try:
        yield publication.tmp
    except OSError as exc:
        publication.discard()
        raise write_error(publication.path, exc) from None
    except BaseException:
        publication.discard()
        raise
    publication.commit()
