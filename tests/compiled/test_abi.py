"""The Python<->C seam declared once (engine/contract/abi.py, outcomes.py): the committed
header csrc/cdyn_abi.h is what the records generate; gcc lays out its structs as ctypes
lays out the Structures built from the same records; a drivers library of another layout
is refused at load time (a cache miss, or a clear error for one just compiled), never
called; and the C sources name every formulation and status by its constant."""

from __future__ import annotations

import ctypes
import re
import shutil

import numpy as np
import pytest

from cdyn.engine.compiled import constants, sources, structs
from cdyn.engine.compiled import drivers as drivers_module
from cdyn.engine.compiled.constants import Unsupported
from cdyn.engine.compiled.toolchain import compile_library, compiler
from cdyn.engine.contract import abi, outcomes
from cdyn.engine.contract.formulations import FORMULATION_RECORDS

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler")
#: Quick builds of the small test libraries (the layout does not depend on -O).
TEST_FLAGS = ["-O0", "-std=gnu99", *sources.DRIVER_LINK_FLAGS]


def test_the_committed_header_is_what_the_records_generate():
    committed = abi.HEADER_PATH.read_text()
    assert committed == abi.header_text(), (
        "csrc/cdyn_abi.h is stale: python -m cdyn.engine.contract.abi --write")
    assert abi.main(["--check"]) == 0


def test_the_header_declares_every_status_and_formulation_code():
    text = abi.HEADER_PATH.read_text()
    for o in outcomes.OUTCOMES:
        assert re.search(rf"\bST_{o.name} = {o.code}\b", text), o.name
    for record in FORMULATION_RECORDS.values():
        if record.c_code is not None:
            assert f"#define CDYN_FORMULATION_{record.c_name} {record.c_code}\n" in text
    assert re.search(r'#define CDYN_ABI_DIGEST "[0-9a-f]{64}"', text)


def test_status_codes_are_distinct_and_the_python_constants_are_theirs():
    codes = [o.code for o in outcomes.OUTCOMES]
    assert len(set(codes)) == len(codes)
    assert len({o.name for o in outcomes.OUTCOMES}) == len(codes)
    for o in outcomes.OUTCOMES:
        assert getattr(constants, f"ST_{o.name}") == o.code
        assert outcomes.outcome(o.code) is o
    # the values C returned before the records existed (cached results name them)
    assert (constants.ST_DONE, constants.ST_PAUSE, constants.ST_RESTART,
            constants.ST_RANK_CHANGED) == (0, 1, 9, 11)


def test_the_digest_covers_types_and_codes_but_not_comments(monkeypatch):
    before = abi.layout_digest()
    reworded = abi.Struct(abi.RUN.c_name, "reworded",
                          tuple(abi.Field(f.name, f.c_type, "another comment")
                                for f in abi.RUN.fields))
    monkeypatch.setattr(abi, "STRUCTS", (reworded, *abi.STRUCTS[1:]))
    assert abi.layout_digest() == before
    retyped = abi.Struct(abi.RUN.c_name, "", tuple(
        abi.Field(f.name, "long" if f.name == "have_f" else f.c_type) for f in abi.RUN.fields))
    monkeypatch.setattr(abi, "STRUCTS", (retyped, *abi.STRUCTS[1:]))
    assert abi.layout_digest() != before


def test_the_drivers_source_digest_covers_the_header_and_every_c_file():
    on_disk = {p.name for p in sources.CSRC.iterdir() if p.suffix in (".c", ".h")}
    assert set(sources.DRIVER_FILES) == on_disk
    assert sources.ABI_HEADER in sources.DRIVER_FILES


def test_no_bare_formulation_or_status_integers_in_the_c_sources():
    bare = re.compile(r"formulation\s*[!=]=\s*\d|FORMULATION_\w+\s+\d|\bST_\w+\s*=\s*\d")
    for name in sources.DRIVER_FILES:
        if name == sources.ABI_HEADER:  # the one place that gives the codes their values
            continue
        for k, line in enumerate((sources.CSRC / name).read_text().splitlines(), 1):
            assert not bare.search(line), f"{name}:{k}: {line.strip()}"


@needs_cc
def test_gcc_lays_out_the_structs_as_ctypes_does(tmp_path):
    """Every member's offset and every struct's size, as gcc computes them from the
    generated header, equal ctypes' for the Structures built from the records."""
    members = [(s, f.name) for s in abi.STRUCTS for f in s.fields]
    probe = tmp_path / "probe.c"
    probe.write_text(
        '#include <stddef.h>\n#include "cdyn_abi.h"\n'
        "long probe(int k) {\n    static const long v[] = {\n"
        + "".join(f"        offsetof({s.c_name}, {name}),\n" for s, name in members)
        + "".join(f"        sizeof({s.c_name}),\n" for s in abi.STRUCTS)
        + "    };\n    return v[k];\n}\n")
    lib_path = tmp_path / "probe.so"
    compile_library(compiler(), [*TEST_FLAGS, f"-I{sources.CSRC}"], probe, lib_path)
    lib = ctypes.CDLL(str(lib_path))
    lib.probe.argtypes, lib.probe.restype = [ctypes.c_int], ctypes.c_long
    by_c_name = dict(zip((s.c_name for s in abi.STRUCTS), structs.STRUCTURES, strict=True))
    for k, (s, name) in enumerate(members):
        assert lib.probe(k) == getattr(by_c_name[s.c_name], name).offset, (s.c_name, name)
    for k, s in enumerate(abi.STRUCTS):
        assert lib.probe(len(members) + k) == ctypes.sizeof(by_c_name[s.c_name]), s.c_name


@needs_cc
def test_the_drivers_library_in_use_has_the_declared_layout():
    lib = drivers_module.drivers().lib
    assert structs.layout_problem(lib) is None
    lib.cdyn_abi_run_size.restype = ctypes.c_long
    assert lib.cdyn_abi_run_size() == ctypes.sizeof(structs.RunState)
    assert lib.cdyn_abi_struct_size(len(abi.STRUCTS)) == -1


def _tampered_drivers(tmp_path, old: str, new: str, digest: str):
    """The drivers compiled from a copy of the sources whose cdyn_abi.h has ``old``
    replaced by ``new`` (a header edited by hand, or generated from other records)."""
    folder = tmp_path / "csrc"
    shutil.copytree(sources.CSRC, folder)
    header = folder / sources.ABI_HEADER
    text = header.read_text()
    assert old in text
    header.write_text(text.replace(old, new))
    path = tmp_path / "tampered.so"
    compile_library(compiler(), [*TEST_FLAGS, sources.digest_define(digest)],
                    folder / sources.DRIVERS_UNIT, path)
    return path


@needs_cc
@pytest.mark.parametrize(("old", "new", "said"), [
    ("    int have_f;", "    long have_f;", "sizeof(cdyn_run_t)"),
    (f'"{abi.layout_digest()}"', '"' + "0" * 64 + '"', "regenerate csrc/cdyn_abi.h"),
])
def test_a_library_of_another_layout_is_a_cache_miss_or_a_clear_error(tmp_path, old, new,
                                                                     said):
    digest = "tampered"
    path = _tampered_drivers(tmp_path, old, new, digest)
    problem = structs.layout_problem(ctypes.CDLL(str(path)))
    assert problem is not None and said in problem
    # a cached library of another layout is removed (compiled anew), never used
    assert drivers_module._open(path, digest, drivers_module.CACHED) is None
    assert not path.exists()
    # one this process just compiled from the sources on disk: the header is stale
    path = _tampered_drivers(tmp_path / "again", old, new, digest)
    with pytest.raises(Unsupported, match="cannot be used"):
        drivers_module._open(path, digest, drivers_module.BUILT)


def test_the_constraint_velocity_accessor_copies_what_it_is_given():
    from cdyn.engine.formulations.constraint_velocity import ConstraintVelocity

    cv = ConstraintVelocity.__new__(ConstraintVelocity)  # the accessor needs no model
    given = np.array([1.0, -2.0])
    cv.dependent_velocities = given
    given[0] = 7.0
    assert cv.dependent_velocities.tolist() == [1.0, -2.0]
