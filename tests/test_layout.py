"""The declarative flat-array layouts: offsets, sizes, named slices and the module constants they generate."""

from __future__ import annotations

import numpy as np
import pytest

from coman_run_env import layout as L
from coman_run_env.body import physics as P
from coman_run_env.control import controller as K
from coman_run_env.control import cpg as CPG
from coman_run_env.control import gait_state as G
from coman_run_env.layout import Block, Field


def test_a_block_lays_its_fields_out_one_after_the_other():
    b = Block("demo", (Field("t", 1, "s"), Field("q", 3, "rad"), Field("empty", 0), Field("f", 2, "N")))
    assert b.size == 6 and b.offsets() == (0, 1, 4, 4)
    assert b.layout() == {"t": (0, 1), "q": (1, 3), "empty": (4, 0), "f": (4, 2)}
    assert b.slice("q") == slice(1, 4) and b.field("f").unit == "N" and "q" in b and "x" not in b


def test_a_view_of_a_field_writes_through_to_the_array():
    b = Block("demo", (Field("a", 2), Field("b", 3)))
    x = np.zeros(b.size)
    b.view(x, "b")[:] = [1.0, 2.0, 3.0]
    np.testing.assert_array_equal(x, [0.0, 0.0, 1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="5 entries"):
        b.view(np.zeros(4), "a")
    with pytest.raises(KeyError, match="no field 'c'"):
        b.offset("c")


def test_export_writes_prefixed_constants_and_refuses_names_bound_to_other_values():
    b = Block("demo", (Field("waist_x", 1), Field("q", 10)))
    ns: dict[str, object] = {}
    b.export(ns, "S_", "N_DEMO")
    assert ns == {"S_WAIST_X": 0, "S_Q": 1, "N_DEMO": 11}
    b.export(ns, "S_", "N_DEMO")                                       # the same values again: fine
    with pytest.raises(ValueError, match="S_Q"):
        b.export({"S_Q": 2}, "S_")


def test_bad_fields_and_duplicate_names_are_rejected():
    with pytest.raises(ValueError, match="identifier"):
        Field("not a name")
    with pytest.raises(ValueError, match="size"):
        Field("x", -1)
    with pytest.raises(ValueError, match="duplicate"):
        Block("demo", (Field("x"), Field("x")))


def test_the_sensor_and_output_constants_are_the_blocks_offsets():
    assert L.N_SENSORS == L.SENSORS.size == 45 and L.N_COUT == L.COUT.size == 185
    for block, prefix in ((L.SENSORS, "S_"), (L.COUT, "C_")):
        for name, offset in block.constants(prefix).items():
            assert getattr(L, name) == offset, name


@pytest.mark.parametrize("module, block, prefix", [
    (K, K.CONSTANTS, "CP_"), (K, K.STATE, "CS_"), (P, P.INDICES, "PI_"), (P, P.CONSTANTS, "PC_"),
    (P, P.STATE, "PS_"), (P, P.RK4_SCRATCH, "RK_"), (P, P.FROZEN, "FRZ_"), (G, G.GAIT_STATE, "G_"),
    (CPG, CPG.CPG_STATE, "C_")])
def test_the_kernel_modules_offsets_are_generated_from_their_blocks(module, block, prefix):
    for name, offset in block.constants(prefix).items():
        assert getattr(module, name) == offset, name
    sizes = [f.size for f in block.fields]
    assert list(block.offsets()) == list(np.cumsum([0, *sizes[:-1]]))


def test_every_table_of_the_layout_file_is_read_by_the_package():
    from pathlib import Path

    from coman_run_env.data_files import read_toml

    tables = read_toml(L.LAYOUTS_FILE)
    sources = "".join(p.read_text() for p in Path(L.__file__).parent.rglob("*.py"))
    unread = [key for key in tables if f'"{key}"' not in sources]
    assert unread == []
    for key, spec in tables.items():
        assert set(spec) == {"title", "fields"}, key
        L.block(key, **{name: 1 for name in _size_names(spec)})


def _size_names(spec: dict) -> set[str]:
    return {f for row in spec["fields"] if isinstance(row[1], str) for f in row[1].split("*") if not f.isdigit()}


def test_a_symbolic_size_is_resolved_from_the_given_sizes_and_a_missing_one_is_named():
    b = L.block("gait_state", mean_samples=3)
    assert b.field("buf").size == 12
    with pytest.raises(KeyError, match="mean_samples"):
        L.block("gait_state")
    with pytest.raises(KeyError, match="no block 'nope'"):
        L.block("nope")
