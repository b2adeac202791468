"""HDF5 result files (the only module that imports h5py).

Files are written atomically through :func:`cdyn.engine.io.publish.publishing`: a
temporary file in the destination folder, flushed and fsynced, then ``os.replace``-d onto
the final name and the folder fsynced. An interrupted or failed write never leaves a
half-written file under the final name and never destroys an earlier result; the final
name is never opened for writing (h5py's open-'w' truncates a file another process is
reading).

The root attribute ``complete`` (True) is the last thing written into the temporary file,
after every dataset; :func:`open_result` refuses a file without it, so no reader in cdyn
takes a truncated or foreign file for a result, even one copied away before the rename.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from cdyn.engine.errors import UsageError
from cdyn.engine.io.publish import TMP_PREFIX, publishing

#: The HDF5 file format version cdyn writes: HDF5 1.8's (read by every HDF5 since 2008,
#: netCDF-4 included), the first that stores large attributes.
LIBVER = "v108"
#: Root attribute written last: a result without it is not a result.
COMPLETE_ATTR = "complete"
#: Test hook (fault-injection campaign, tests/test_faults.py): seconds to sleep after the
#: datasets are written and before the ``complete`` flag and the rename, so that a test can
#: kill -9 a real writer inside its write stage deterministically. Unset in normal use.
WRITE_DELAY_ENV = "CDYN_FAULT_WRITE_DELAY"


def write_text_atomic(path: Path, text: str) -> None:
    """Write a small text file atomically (:func:`~cdyn.engine.io.publish.publishing`: the
    final name is never truncated; a killed writer's temporary is found and removed).

    Raises
    ------
    UsageError
        When the folder cannot be created or written.
    """
    with publishing(Path(path), ".tmp") as tmp, open(tmp, "w") as handle:
        handle.write(text)


def preload() -> str:
    """Import h5py now (a run's stop latency on a signal then excludes its import);
    returns its version."""
    import h5py

    return h5py.__version__


def write_atomic(path: Path, fill, check=None) -> None:
    """Create ``path`` by calling ``fill(h5file)`` on a temporary file, then renaming it.

    ``check()``, when given, is called before the file is marked complete (and during the
    test hook's delay); it raises to abort the write (a signal that arrived while a
    ``__del__``/weakref callback ran, where Python ignores the handler's exception).

    Raises
    ------
    UsageError
        When the folder cannot be created or written (read-only, disk full, ...).
    """
    import h5py

    with publishing(Path(path), ".h5") as tmp:
        # libver v108 (HDF5 1.8 on): an attribute past 64 KB is stored densely, where the
        # earliest format refuses it ("object header message is too large"): the names
        # of a family's 4,096 coordinates or more (16 bytes each) are one attribute.
        with h5py.File(tmp, "w", track_order=True, libver=(LIBVER, LIBVER)) as f:
            fill(f)
            f.flush()
            delay = os.environ.get(WRITE_DELAY_ENV)
            if delay:
                deadline = time.monotonic() + float(delay)
                while time.monotonic() < deadline:
                    time.sleep(0.05)
                    if check is not None:
                        check()
            if check is not None:
                check()
            f.attrs[COMPLETE_ATTR] = np.bool_(True)  # last: marks the datasets as whole
            f.flush()


def write_document(path: Path, document: dict, fill) -> None:
    """Publish a JSON document by the output's suffix: ``.json`` writes the document
    itself, ``.h5``/``.hdf5`` calls ``fill(h5py.File)`` (as :func:`write_atomic`), which
    lays it out as HDF5.

    Raises
    ------
    UsageError
        Another suffix (``-o`` names the choices), or the write failed.
    """
    path = Path(path)
    if path.suffix == ".json":
        write_text_atomic(path, json.dumps(document, indent=2))
        return
    if path.suffix not in (".h5", ".hdf5"):
        raise UsageError(f"-o: unknown output type '{path.suffix}' (use .json or .h5)")
    write_atomic(path, fill)


def root_format(path: Path) -> str | None:
    """The root ``format`` attribute of an HDF5 file (``"cdyn.run"``,
    ``"cdyn.checkpoint"``, ...), None when ``path`` is not a readable HDF5 file or has none.
    Never raises: it only tells whose a file is (a writer may replace only its own)."""
    import h5py

    try:
        with h5py.File(path, "r") as f:
            value = f.attrs.get("format")
            return None if value is None else _text(value)
    except (OSError, ValueError):
        return None


def _text(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


@contextlib.contextmanager
def open_result(path: Path, fmt: str | None = None, what: str = "result"):
    """Open a cdyn result file for reading, refusing anything that is not a whole result.

    Parameters
    ----------
    path : Path
    fmt : str, optional
        The required root ``format`` attribute (e.g. ``"cdyn.run"``); any when None.
    what : str
        Prefix of the error messages (e.g. ``"plot fig2"``).

    Yields
    ------
    h5py.File
        Open read-only; closed on exit.

    Raises
    ------
    UsageError
        When the file is missing, not HDF5, of another format, or lacks the ``complete``
        flag (a half-written file or one from a writer that never finished).
    """
    import h5py

    path = Path(path)
    if path.is_dir():
        raise UsageError(f"{what}: {path} is a directory, not a result file")
    if not path.is_file():
        raise UsageError(f"{what}: {path} does not exist")
    try:
        # Opened first as a plain file: h5py reports an unreadable file as "unable to
        # open", which said "not an HDF5 file" of a result one may not read.
        with path.open("rb"):
            pass
        f = h5py.File(path, "r")
    except PermissionError:
        raise UsageError(f"{what}: {path}: permission denied (cannot read it)") from None
    except OSError:
        raise UsageError(f"{what}: {path} is not an HDF5 file (or is truncated)") from None
    with f:
        if fmt is not None and _text(f.attrs.get("format", "")) != fmt:
            raise UsageError(f"{what}: {path} is not a `{fmt.replace('.', ' ')}` result")
        if not bool(f.attrs.get(COMPLETE_ATTR, False)):
            raise UsageError(f"{what}: {path} is incomplete (no '{COMPLETE_ATTR}' flag: its "
                             "writer did not finish)")
        yield f


def data_digest(group, rows: int = 65536) -> str:
    """SHA-256 of every dataset under ``group`` (names, dtypes, shapes and values, in name
    order), read ``rows`` rows at a time. Attributes (timings, versions, the dimension-scale
    references) are left out, so two runs of the same input give the same digest when
    their data are bit-identical. Strings are hashed by their UTF-8 bytes (an object array's
    own bytes are memory addresses)."""
    import h5py

    def values(block) -> bytes:
        block = np.asarray(block)
        if block.dtype == object:
            return "\0".join(_text(v) for v in block.ravel()).encode()
        return np.ascontiguousarray(block).tobytes()

    names = []
    group.visititems(lambda name, obj: names.append(name) if isinstance(obj, h5py.Dataset)
                     else None)
    digest = hashlib.sha256()
    for name in sorted(names):
        ds = group[name]
        digest.update(f"{name}|{ds.dtype.str}|{ds.shape}|".encode())
        if ds.shape == () or ds.size == 0:
            digest.update(values(ds[()]))
            continue
        for start in range(0, ds.shape[0], rows):
            digest.update(values(ds[start:start + rows]))
    return digest.hexdigest()


def set_attrs(group, attrs: dict) -> None:
    """Store attributes, converting None to "" and dicts to JSON."""
    for key, value in attrs.items():
        if value is None:
            value = ""
        elif isinstance(value, dict):
            value = json.dumps(value, sort_keys=True)
        elif isinstance(value, bool):
            value = np.bool_(value)
        put_attr(group, key, value)


#: Python and numpy scalar types whose attribute put_attr writes itself, by the numpy
#: dtype h5py would give them (str: h5py's variable-length UTF-8 string type).
_SCALAR_DTYPES = {float: np.dtype("f8"), np.float64: np.dtype("f8"), int: np.dtype("i8"),
                  np.int64: np.dtype("i8"), np.bool_: np.dtype("?")}


def put_attr(obj, key: str, value) -> None:
    """``obj.attrs[key] = value``, with the same HDF5 type and shape, in half the time for
    a new scalar (str, float, int, numpy bool): h5py's general path (dtype guessing, an
    array conversion, an existence check) was ~70 us per attribute, and a result file has
    ~130 of them (8-15 ms of every run). Anything else, or an existing name, takes
    h5py's path."""
    import h5py
    from h5py import h5a, h5s, h5t

    kind = type(value)
    if kind is str:
        dtype = h5py.string_dtype()
        data = np.array(value, dtype=dtype)
    elif kind in _SCALAR_DTYPES and not (kind is int and not -2**63 <= value < 2**63):
        dtype = _SCALAR_DTYPES[kind]
        data = np.array(value, dtype=dtype)
    else:
        obj.attrs[key] = value
        return
    name = key.encode("utf-8")
    if h5a.exists(obj.id, name):
        obj.attrs[key] = value
        return
    attr = h5a.create(obj.id, name, h5t.py_create(dtype, logical=True),
                      h5s.create(h5s.SCALAR))
    attr.write(data, mtype=h5t.py_create(dtype))


class ArraySpool:
    """A growing (N, width) float64 array kept on disk, appended row by row or in blocks
    and read back by row ranges: memory stays at one block however many rows there are.

    The rows live in an unlinked temporary file (``tempfile.TemporaryFile``, in
    ``$TMPDIR``), so nothing is left behind even when the process is killed with -9.
    """

    def __init__(self, width: int, block_rows: int = 65536):
        self.width = int(width)
        self._file = tempfile.TemporaryFile(prefix=TMP_PREFIX, buffering=0)
        self._rows = 0
        self._buf = np.empty((max(1, block_rows), self.width))
        self._fill = 0

    def __len__(self) -> int:
        return self._rows + self._fill

    def append(self, row) -> None:
        """Add one row (anything of length ``width``)."""
        self._buf[self._fill] = row
        self._fill += 1
        if self._fill == len(self._buf):
            self.flush()

    def extend(self, block) -> None:
        """Add rows ((k, width) or (k,) when width is 1)."""
        block = np.ascontiguousarray(block, dtype=float).reshape(-1, self.width)
        self.flush()
        self._file.write(block.tobytes())
        self._rows += len(block)

    def flush(self) -> None:
        if self._fill:
            self._file.write(self._buf[:self._fill].tobytes())
            self._rows += self._fill
            self._fill = 0

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows start..stop-1 as a (stop - start, width) array."""
        self.flush()
        start, stop = max(0, start), min(stop, self._rows)
        if stop <= start:
            return np.empty((0, self.width))
        out = np.empty((stop - start, self.width))
        # straight into the array (os.pread would hold a bytes copy as well)
        done = os.preadv(self._file.fileno(), [memoryview(out).cast("B")],
                         start * 8 * self.width)
        if done != out.nbytes:
            raise OSError(f"short read from a sample spool ({done} of {out.nbytes} bytes)")
        return out

    def close(self) -> None:
        self._file.close()


def write_dataset_chunked(group, name: str, rows: int, width: int | None, read,
                          names: list[str] | None = None, block_rows: int = 65536) -> None:
    """A float64 dataset of shape (rows,) (``width`` None) or (rows, width), filled from
    ``read(start, stop)`` one block of rows at a time (the streamed counterpart of
    :func:`write_dataset`; the stored values are the same)."""
    shape = (rows,) if width is None else (rows, width)
    ds = group.create_dataset(name, shape=shape, dtype=float)
    for start in range(0, rows, block_rows):
        stop = min(rows, start + block_rows)
        ds[start:stop] = read(start, stop)
    if names is not None:
        import h5py

        ds.attrs.create("names", list(names), dtype=h5py.string_dtype())


def write_string_dataset(group, name: str, values: list[str]) -> None:
    """A dataset of variable-length UTF-8 strings."""
    import h5py

    group.create_dataset(name, data=list(values), dtype=h5py.string_dtype())


def set_string_list_attr(obj, key: str, values: list[str]) -> None:
    """An attribute holding a list of variable-length UTF-8 strings."""
    import h5py

    obj.attrs.create(key, list(values), dtype=h5py.string_dtype())


def write_dataset(group, name: str, data, names: list[str] | None = None) -> None:
    ds = group.create_dataset(name, data=np.asarray(data, dtype=float))
    if names is not None:
        import h5py

        ds.attrs.create("names", list(names), dtype=h5py.string_dtype())
