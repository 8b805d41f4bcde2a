"""Grids, tables and variant names (cgdsl.batch.variants)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from cgdsl.batch.variants import (
    VariantSpecError,
    make_variants,
    parse_grid,
    read_table,
    value_text,
)


def test_range_includes_the_stop_and_is_exact_in_decimal() -> None:
    assert parse_grid(["width=40:80:10"]) == [("width", ["40", "50", "60", "70", "80"])]
    # 0.1 steps: no 0.30000000000000004 drift
    assert parse_grid(["t=0.1:0.5:0.1"])[0][1] == ["0.1", "0.2", "0.3", "0.4", "0.5"]
    assert parse_grid(["n=3:1:-1"])[0][1] == ["3", "2", "1"]
    assert parse_grid(["n=1:3"])[0][1] == ["1", "2", "3"]


def test_lists_split_at_top_level_commas_only() -> None:
    axes = parse_grid(['holes=[true,false]', 'size=[[1, 2], [3, 4]]', 'label=["a,b", c]'])
    assert axes == [("holes", ["true", "false"]), ("size", ["[1, 2]", "[3, 4]"]),
                    ("label", ['"a,b"', "c"])]


def test_product_order_and_readable_unique_names() -> None:
    variants = make_variants(parse_grid(["width=40:50:10", "holes=[true,false]"]))
    assert [v.name for v in variants] == ["width-40_holes-true", "width-40_holes-false",
                                          "width-50_holes-true", "width-50_holes-false"]
    assert variants[1].params == {"width": "40", "holes": "false"}
    # names that would collide after cleaning get -2, -3
    same = make_variants(parse_grid(['s=["a b", "a/b", ab]']))
    assert len({v.name for v in same}) == 3


@pytest.mark.parametrize("spec", ["width", "width=", "width=1:2:0", "width=1:5:-1",
                                  "1x=3", "w=[]", "w=[1,,2]", "w=a:b"])
def test_bad_grids_are_refused(spec: str) -> None:
    with pytest.raises(VariantSpecError):
        parse_grid([spec])


def test_grid_from_python_values() -> None:
    axes = parse_grid({"width": [40, 50.0, 0.25], "holes": [True, False], "n": "1:2"})
    assert axes == [("width", ["40", "50", "0.25"]), ("holes", ["true", "false"]),
                    ("n", ["1", "2"])]
    assert value_text([1, "x", True]) == '[1, "x", true]'


def test_csv_table_with_name_column_and_empty_cells(tmp_path: Path) -> None:
    path = tmp_path / "v.csv"
    path.write_text("name,width,holes\nsmall,40,true\n,60,\n")
    rows = read_table(path)
    assert rows == [("small", {"width": "40", "holes": "true"}), (None, {"width": "60"})]
    assert [v.name for v in make_variants([], rows)] == ["small", "width-60"]


def test_json_list_and_customizer_tables(tmp_path: Path) -> None:
    plain = tmp_path / "v.json"
    plain.write_text(json.dumps([{"name": "a", "width": 40, "holes": False},
                                 {"width": 55.5, "size": [1, 2]}]))
    assert read_table(plain) == [("a", {"width": "40", "holes": "false"}),
                                 (None, {"width": "55.5", "size": "[1, 2]"})]
    custom = tmp_path / "c.json"
    custom.write_text(json.dumps({"parameterSets": {"big one": {"width": "80",
                                                                "holes": "true"}},
                                  "fileFormatVersion": "1"}))
    rows = read_table(custom)
    assert rows == [("big one", {"width": "80", "holes": "true"})]
    # a table row times the grid
    variants = make_variants(parse_grid(["thick=[2,3]"]), rows)
    assert [(v.name, v.params["thick"]) for v in variants] == [
        ("big one_thick-2", "2"), ("big one_thick-3", "3")]


@pytest.mark.parametrize("text", ["", "name\n", "a,a\n1,2\n", "w\n1,2\n"])
def test_bad_csv_tables(tmp_path: Path, text: str) -> None:
    path = tmp_path / "v.csv"
    path.write_text(text)
    with pytest.raises(VariantSpecError):
        read_table(path)


def test_bad_names_and_json(tmp_path: Path) -> None:
    for name in ["../x", ".hidden", "sweep.json", "a/b"]:
        with pytest.raises(VariantSpecError):
            make_variants([], [(name, {})])
    bad = tmp_path / "b.json"
    bad.write_text("{not json")
    with pytest.raises(VariantSpecError, match=r"b.json:1:2"):
        read_table(bad)
    with pytest.raises(VariantSpecError):
        read_table(tmp_path / "missing.csv")
