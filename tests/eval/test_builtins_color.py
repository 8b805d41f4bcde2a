"""The color() builtin in scripts: OpenSCAD's call forms, chains, lists, errors at the
call, `.color`, transforms keeping it; export(..., name = ...) no longer clashes with the
export file argument."""

from __future__ import annotations

import pytest

import cgdsl
from cgdsl.errors import CgdslError


def _run(tmp_path, text, **kw):
    p = tmp_path / "c.cg"
    p.write_text(text)
    return cgdsl.run(p, **kw)


def test_forms(tmp_path):
    res = _run(
        tmp_path,
        """
        echo((color("red") cube(1)).color);
        echo((color([0, 0.5, 1]) cube(1)).color);
        echo((color([0, 0.5, 1, 0.25]) cube(1)).color);
        echo((color("#ff8000") cube(1)).color);
        echo((color("red", alpha = 0.5) cube(1)).color);
        echo((color("red", 0.5) cube(1)).color);
        echo((color(c = "Blue") cube(1)).color);
        echo((color(c = "lime", alpha = 0.1) cube(1)).color);
        echo(color("red", cube(1)).color);
        echo((translate([1, 0, 0]) color("red") cube(1)).color);
        echo((color("red") translate([1, 0, 0]) cube(1)).color);
        echo(cube(1).color);
        echo((color("teal") catmull_clark(box_cage(size = [1, 1, 1]), levels = 1)).color);
        xs = color("red", [cube(1), sphere(1)]);
        echo(xs[0].color, xs[1].color);
        """,
    )
    got = [e.text if hasattr(e, "text") else str(e) for e in res.echoes]
    want = [
        "[1, 0, 0, 1]", "[0, 0.5, 1, 1]", "[0, 0.5, 1, 0.25]", "[1, 0.50196", "[1, 0, 0, 0.5]",
        "[1, 0, 0, 0.5]", "[0, 0, 1, 1]", "[0, 1, 0, 0.1]", "[1, 0, 0, 1]", "[1, 0, 0, 1]",
        "[1, 0, 0, 1]", "undef", "[0, 0.50196", "[1, 0, 0, 1] [1, 0, 0, 1]",
    ]
    assert len(got) == len(want)
    for g, w in zip(got, want):
        assert w in g, (g, w)


@pytest.mark.parametrize(
    "call, words",
    [
        ('color("rde") cube(1)', "did you mean 'red'"),
        ("color([2, 0, 0]) cube(1)", "0..1"),
        ('color("red")', "solid or surface"),
        ('color("red", 0.5, 1, cube(1))', "too many"),
        ("color(1) cube(1)", "colour name"),
        ('color("red", alpha = "x") cube(1)', "alpha"),
        ('color("red") polygon([[0, 0], [1, 0], [0, 1]])', "solid or surface"),
    ],
)
def test_errors_at_the_call(tmp_path, call, words):
    with pytest.raises(CgdslError, match=words.replace("(", r"\(")) as info:
        _run(tmp_path, f"x = {call};\n")
    assert info.value.span is not None and info.value.span.line == 1


def test_export_name_option(tmp_path):
    res = _run(
        tmp_path,
        'export(cube(1), "a.stl", name = "lid");\nexport(cube(1), "b.3mf", name = "lid");\n',
        out_dir=tmp_path / "o",
    )
    assert [e.options for e in res.exports] == [{"name": "lid"}, {"name": "lid"}]
    assert (tmp_path / "o" / "a.stl").read_bytes()[:80].rstrip() == b"cgdsl binary STL: lid"


def test_booleans_keep_the_first_operands_colour(tmp_path):
    res = _run(
        tmp_path,
        """
        a = color("red") cube(2);
        b = color("blue") cube(1);
        echo((a - b).color, (a & b).color, (a + b).color, (a + color("red") sphere(1)).color);
        """,
    )
    assert res.echoes[0].text.endswith("[1, 0, 0, 1] [1, 0, 0, 1] undef [1, 0, 0, 1]")
