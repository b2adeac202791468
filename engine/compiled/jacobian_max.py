"""The elementwise maxima of |phi_q| and |d [phi_dot; psi] / d q_dot| over a run's scale
samples (the residual tolerances' gradients, ``run/postprocess.py``), in O(nonzeros of A)
per sample.

The generated functions ``cdyn_position_jac`` and ``cdyn_velocity_jac`` write the structural
nonzeros of their Jacobian into a dense row-major buffer and never any other entry. Both
Jacobians are A's rows (codegen.py: A = [phi_q; psi_q_dot], the same matrices; the
family's loops write the same members with the same range guard as A's pattern), so the
entries written are the descriptor's pattern (``nz_row``, ``nz_col``; for phi_q its rows
below h). This holds for the libraries a run's ``LibraryModel`` wraps (codegen.py,
family_codegen.py, sens_codegen.py); an active-set library of contact_codegen.py appends
its contact rows to phi_q and to A at different row positions and is never read here.

The maxima are kept over those entries only, and the buffers are anonymous mappings whose
pages stay the kernel's zero page until a write: a sample costs its nonzeros, where |J|
and the maximum over whole (m, n) arrays of fresh (huge) pages cost O(m n) (1.6 s of the
CPU of a warm run of the chain at 3000 links, much of it the kernel zeroing pages).
"""

from __future__ import annotations

import contextlib
import ctypes
import mmap
from collections.abc import Callable

import numpy as np

#: The bits of a NaN whose payload no floating-point operation produces (arithmetic NaNs
#: carry the default payload or one of their inputs'): a buffer entry that still holds it
#: after a generated function ran was not written by that function. Used only when the
#: descriptor's pattern cannot be read.
WRITTEN_SENTINEL = np.uint64(0x7FF4_C0D7_5E47_1E01)
#: Maxima of at least this many entries (rows x n: the chain from about 500 links) are
#: returned as a sparse matrix over the entries written: the residual tolerances multiply
#: them by a vector, which over the dense (rows, n) array reads every entry (about 1 s of
#: a run of the chain at 10000 links, O(m n)) and over the sparse one its nonzeros.
#: Smaller maxima stay dense arrays, whose product rounds as it always has.
SPARSE_MAX_MIN_ENTRIES = 1 << 19


class _DescriptorHead(ctypes.Structure):
    """The leading fields of ``cdyn_model_t`` (csrc/cdyn_model.h), up to A's pattern."""

    _fields_ = [("abi", ctypes.c_int), ("n", ctypes.c_int), ("m", ctypes.c_int),
                ("h", ctypes.c_int), ("np", ctypes.c_int), ("ninv", ctypes.c_int),
                ("mass", ctypes.c_int), ("nw", ctypes.c_int), ("nnz", ctypes.c_int),
                ("nz_row", ctypes.POINTER(ctypes.c_int)),
                ("nz_col", ctypes.POINTER(ctypes.c_int))]


def descriptor_pattern(md: ctypes.c_void_p, n: int, m: int, h: int
                       ) -> tuple[np.ndarray, np.ndarray] | None:
    """(rows, columns) of A's structural nonzeros (nnz,) in the descriptor's order (the
    order of ``cdyn_constraint_nonzeros``'s values), read from the descriptor ``md``; None
    when its sizes are not (n, m, h) or an index is out of range (a layout this reader
    does not know)."""
    head = _DescriptorHead.from_address(md.value)
    nnz = head.nnz
    if (head.n, head.m, head.h) != (n, m, h) or not 0 <= nnz <= m * n:
        return None
    if not nnz:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    rows = np.ctypeslib.as_array(head.nz_row, shape=(nnz,)).astype(np.int64)
    cols = np.ctypeslib.as_array(head.nz_col, shape=(nnz,)).astype(np.int64)
    if rows.min() < 0 or rows.max() >= m or cols.min() < 0 or cols.max() >= n:
        return None
    return rows, cols


def structural_pattern(md: ctypes.c_void_p, n: int, m: int, h: int
                       ) -> tuple[np.ndarray, np.ndarray] | None:
    """(rows, flat indices row * n + column) of A's structural nonzeros (nnz,), ascending,
    read from the descriptor ``md``; None as :func:`descriptor_pattern` (the caller finds
    the entries by writing)."""
    pattern = descriptor_pattern(md, n, m, h)
    if pattern is None:
        return None
    rows, cols = pattern
    flat = rows * n + cols
    order = np.argsort(flat, kind="stable")
    return rows[order], flat[order]


def lazy_zeros(rows: int, n: int) -> np.ndarray:
    """A (rows, n) float64 array of zeros in a private anonymous mapping: its pages are
    the kernel's zero page until written (a read costs no memory), 4 KB at a time
    (numpy advises transparent huge pages for its large arrays, and a write then faults
    in and zeroes 2 MB)."""
    size = rows * n
    # MAP_PRIVATE: a read of an untouched page maps the shared zero page. Python's
    # default for an anonymous mmap is MAP_SHARED (shmem), where a read allocates the
    # page: a matrix-vector product over the ring's (10000, 20000) maxima made 3.2 GB
    # resident.
    buffer = mmap.mmap(-1, max(8 * size, 1), flags=mmap.MAP_PRIVATE)
    # 4 KB pages also where the machine puts transparent huge pages on every mapping
    # (enabled = always): a write would fault in 2 MB, and without the huge zero page
    # (use_zero_page = 0) a read would too; a kernel without huge pages refuses (EINVAL)
    with contextlib.suppress(AttributeError, OSError):
        buffer.madvise(mmap.MADV_NOHUGEPAGE)
    return np.frombuffer(buffer, dtype=float, count=size).reshape(rows, n)


def jacobian_max(write: Callable[[int, int], None], K: int, rows: int, n: int,
                 written: np.ndarray | None):
    """max over k < K of |J_k| (rows, n), elementwise (``np.fmax`` from zeros), where
    ``write(k, address)`` has the generated function write J_k's entries into the
    row-major buffer at ``address``.

    ``written`` holds the flat indices of the entries the function writes (the
    structural pattern); None: found at the first sample, as the entries that no longer
    hold WRITTEN_SENTINEL (an O(rows n) pass). The result equals the dense definition's
    bit for bit: the same numbers in the same order per entry, and zeros elsewhere.

    Returns
    -------
    ndarray (rows, n), or scipy.sparse.csr_array (rows, n)
        Sparse, holding exactly the written entries, from SPARSE_MAX_MIN_ENTRIES
        entries on (K >= 1); else a dense array (lazily zeroed)."""
    J = lazy_zeros(rows, n)
    flat = J.reshape(-1)
    if written is None:
        flat.view(np.uint64).fill(WRITTEN_SENTINEL)
    top = None
    for k in range(K):
        write(k, J.ctypes.data)
        if written is None:
            written = np.flatnonzero(flat.view(np.uint64) != WRITTEN_SENTINEL)
        if top is None:
            top = np.zeros(len(written))
        np.fmax(top, np.abs(flat[written]), out=top)
    if top is not None and rows * n >= SPARSE_MAX_MIN_ENTRIES:
        from scipy.sparse import csr_array

        return csr_array((top, (written // n, written % n)), shape=(rows, n))
    J_max = lazy_zeros(rows, n)
    if top is not None:
        J_max.reshape(-1)[written] = top
    return J_max
