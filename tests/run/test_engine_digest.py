"""The warm-run key's digest of the engine's source is a content hash, kept in the cache
under a stamp of the files' sizes and mtimes (reading ~130 files was 50-110 ms of every
warm run)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import cdyn.engine.run.warm as warm


def _content_digest() -> str:
    root = Path(warm.__file__).resolve().parents[1]
    paths = sorted(p for p in root.rglob("*") if p.suffix in (".py", ".c", ".h")
                   and "__pycache__" not in p.parts)
    h = hashlib.sha256()
    for path in paths:
        h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def test_digest_is_the_content_hash_and_is_read_back_from_its_memo(fresh_cache):
    warm.engine_digest.cache_clear()
    try:
        assert warm.engine_digest() == _content_digest()
        memos = list((fresh_cache / "runs").glob("engine-*.digest"))
        assert len(memos) == 1
        # the next process (a cleared functools cache) reads the memo, not the files
        memos[0].write_text("f" * 64)
        warm.engine_digest.cache_clear()
        assert warm.engine_digest() == "f" * 64
        memos[0].write_text("not a digest")  # a damaged memo is recomputed
        warm.engine_digest.cache_clear()
        assert warm.engine_digest() == _content_digest()
    finally:
        warm.engine_digest.cache_clear()
