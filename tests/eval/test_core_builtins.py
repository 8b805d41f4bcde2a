"""Core builtins: math in degrees, lists, strings, type tests, echo, assert, export."""

from __future__ import annotations

import math

import numpy as np
import pytest

from cgdsl.errors import AssertionFailed, EvalError, ExportError
from cgdsl.eval.evaluator import evaluate_source


def ev(expr: str) -> object:
    return evaluate_source(f"r = {expr};").names["r"]


@pytest.mark.parametrize("deg", [0, 30, 45, 60, 90, 120, 180, 270, 300, -45, 725, 12.5])
def test_trig_is_in_degrees(deg: float) -> None:
    rad = math.radians(deg)
    assert ev(f"sin({deg})") == pytest.approx(math.sin(rad), abs=1e-15)
    assert ev(f"cos({deg})") == pytest.approx(math.cos(rad), abs=1e-15)
    assert ev(f"sin({deg}) ^ 2 + cos({deg}) ^ 2") == pytest.approx(1.0, abs=1e-15)


def test_exact_values_at_common_angles() -> None:
    assert ev("sin(180)") == 0.0 and ev("cos(90)") == 0.0 and ev("sin(30)") == 0.5
    assert ev("cos(60)") == 0.5 and ev("cos(180)") == -1.0 and ev("sin(-90)") == -1.0
    assert ev("tan(45)") == pytest.approx(1.0, abs=1e-15)


def test_inverse_trig_in_degrees() -> None:
    assert ev("asin(0.5)") == pytest.approx(30.0)
    assert ev("acos(0.5)") == pytest.approx(60.0)
    assert ev("atan(1)") == pytest.approx(45.0)
    # atan2 covers all four quadrants: (y, x) order as in C and OpenSCAD
    assert ev("atan2(1, -1)") == pytest.approx(135.0)
    assert ev("atan2(-1, -1)") == pytest.approx(-135.0)
    assert ev("deg(PI)") == pytest.approx(180.0) and ev("rad(180)") == pytest.approx(math.pi)


@pytest.mark.parametrize(
    "expr, expected",
    [
        ("abs(-2)", 2.0), ("sign(-3)", -1.0), ("sign(0)", 0.0), ("sqrt(16)", 4.0),
        ("pow(2, 10)", 1024.0), ("exp(0)", 1.0), ("ln(E)", 1.0), ("log(1000)", 3.0),
        ("log(8, 2)", 3.0), ("floor(-1.5)", -2.0), ("ceil(-1.5)", -1.0),
        ("round(2.5)", 3.0), ("round(-2.5)", -3.0), ("round(2.4)", 2.0),
        ("min(3, 1, 2)", 1.0), ("max([3, 1, 2])", 3.0), ("sum([1, 2, 3.5])", 6.5),
        ("sum([])", 0.0), ("sum([[1, 2], [3, 4]])", (4.0, 6.0)),
        ("norm([3, 4])", 5.0), ("dot([1, 2, 3], [4, 5, 6])", 32.0),
        ("cross([1, 0, 0], [0, 1, 0])", (0.0, 0.0, 1.0)), ("cross([1, 0], [0, 1])", 1.0),
        ("unit([0, 3, 4])", (0.0, 0.6, 0.8)),
        ("len([1, 2, 3])", 3.0), ('len("abcd")', 4.0), ("len([])", 0.0),
        ("concat([1], [2, 3], [])", (1.0, 2.0, 3.0)), ("reverse([1, 2])", (2.0, 1.0)),
        ("slice([1, 2, 3, 4], 1, 3)", (2.0, 3.0)), ("slice([1, 2, 3], -2)", (2.0, 3.0)),
        ("flatten([[1], [2, 3]])", (1.0, 2.0, 3.0)),
        ("map(x -> x * x, [1, 2, 3])", (1.0, 4.0, 9.0)),
        ("filter(x -> x > 1, [1, 2, 3])", (2.0, 3.0)),
        ("reduce((a, b) -> a + b, [1, 2, 3], 10)", 16.0),
        ('str("w=", 60, " ", [1, 2.5], true)', "w=60 [1, 2.5]true"),
        ("zip([1, 2], [3, 4])", ((1.0, 3.0), (2.0, 4.0))),
        ('enumerate(["a", "b"])', ((0.0, "a"), (1.0, "b"))),
        ("sort([3, 1, 2])", (1.0, 2.0, 3.0)), ('sort(["b", "a"])', ("a", "b")),
        ("all([true, 1 < 2])", True), ("all([])", True), ("any([false, false])", False),
        ("lerp(2, 4, 0.25)", 2.5), ("lerp([0, 0], [2, 4], 0.5)", (1.0, 2.0)),
        ("clamp(5, 0, 3)", 3.0), ("clamp(-1, 0, 3)", 0.0),
        ("is_num(1)", True), ("is_num(true)", False), ('is_string("a")', True),
        ("is_list([])", True), ("is_bool(false)", True), ("is_function(x -> x)", True),
        ("is_function(sin)", True), ("is_undef(undef)", True), ('type([1])', "list"),
    ],
)
def test_core_values(expr: str, expected: object) -> None:
    got = ev(expr)
    if isinstance(expected, float):
        assert got == pytest.approx(expected, rel=1e-15)
    else:
        assert got == expected


def test_cross_is_orthogonal_and_matches_numpy() -> None:
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=3), rng.normal(size=3)
    got = np.array(ev(f"cross({a.tolist()}, {b.tolist()})"))
    assert np.allclose(got, np.cross(a, b))
    assert abs(got @ a) < 1e-12 and abs(got @ b) < 1e-12


@pytest.mark.parametrize(
    "expr, message",
    [
        ("sqrt(-1)", "sqrt(): square root of a negative number (-1)"),
        ("ln(0)", "ln(): logarithm of a non-positive number (0)"),
        ("log(10, 1)", "log(): logarithm base must be positive and not 1 (got 1)"),
        ("asin(2)", "asin(): argument must lie in [-1, 1], got 2"),
        ("tan(90)", "tan(): infinite at 90 degrees"),
        ("exp(1000)", "exp(): number overflow: exp(1000)"),
        ("min()", "min(): needs at least one number"),
        ('max(1, "a")', 'max(): item 1 is string "a", not a number'),
        ("norm([])", "norm(): `v` must be a non-empty vector of numbers, got []"),
        ("dot([1], [1, 2])", "dot(): vectors of different lengths (1 and 2)"),
        ("cross([1, 2, 3], [1, 2])", "cross(): needs two 3D (or two 2D) vectors"),
        ("unit([0, 0])", "unit(): the zero vector has no direction"),
        ("len(3)", "len(): has no length: number"),
        ("filter(x -> 1, [1])", "filter(): the function must return a bool, got number"),
        ("flatten([1])", "flatten(): item 0 is number, not a list"),
        ('error("custom failure")', "custom failure"),
        ("zip([1], [1, 2])", "zip(): lists of different lengths (1, 2)"),
        ('sort([1, "a"])', "sort(): sorts a list of numbers or a list of strings"),
        ("all([1])", "all(): item 0 is number 1, not a bool"),
        ("clamp(1, 3, 0)", "clamp(): empty interval: lo = 3 > hi = 0"),
    ],
)
def test_core_errors(expr: str, message: str) -> None:
    with pytest.raises(EvalError) as info:
        evaluate_source(f"r = {expr};")
    assert info.value.message.startswith(message)


def test_echo_records_text_and_span() -> None:
    result = evaluate_source('w = 60;\necho("width", w, [1, 2], ok = true);', "e.cg")
    [echo] = result.echoes
    assert echo.text == "width 60 [1, 2] ok = true"
    assert echo.span.line == 2


def test_assert_records_results_and_stops_on_failure() -> None:
    result = evaluate_source("assert(1 < 2);\nassert(true, \"fine\");")
    assert [(a.passed, a.message) for a in result.assertions] == [
        (True, "`1 < 2`"), (True, "fine")]
    with pytest.raises(AssertionFailed) as info:
        evaluate_source("assert(2 < 1, \"order\");\necho(\"never\");")
    assert info.value.message == "assertion failed: order"
    with pytest.raises(EvalError, match="argument `condition` must be bool, got number 1"):
        evaluate_source("assert(1);")


def test_export_records_value_name_options_span() -> None:
    result = evaluate_source('v = [1, 2];\nexport(v, "parts/v.json", tol = 0.02, binary = true);',
                             "x.cg")
    [exp] = result.exports
    assert exp.value == (1.0, 2.0) and exp.name == "parts/v.json"
    assert dict(exp.options) == {"tol": 0.02, "binary": True}
    assert exp.span.line == 2


@pytest.mark.parametrize(
    "name, message",
    [
        ("/abs/part.stl", "is absolute"),
        ("../part.stl", "leaves the output folder"),
        ("a/../../part.stl", "leaves the output folder"),
        ("C:/part.stl", "must use `/` and be relative"),
        ("a\\\\b.stl", "must use `/` and be relative"),
        ("part.exe", "has no known file type"),
        ("", "empty or invalid"),
    ],
)
def test_export_names_are_confined(name: str, message: str) -> None:
    with pytest.raises(ExportError) as info:
        evaluate_source(f'export([1], "{name}");')
    assert message in info.value.message
    assert info.value.span is not None


def test_export_twice_to_the_same_name_fails() -> None:
    with pytest.raises(ExportError, match="already exported"):
        evaluate_source('export([1], "a.json");\nexport([2], "a.json");')
    with pytest.raises(EvalError, match="nothing to export"):
        evaluate_source('export(undef, "a.json");')


def test_str_never_truncates_silently() -> None:
    from cgdsl.eval.evaluator import Limits

    text = ev("str([for (i = [0 : 4999]) i])")
    assert text.startswith("[0, 1, 2") and text.endswith("4998, 4999]")
    with pytest.raises(EvalError, match="more than 100 characters"):
        evaluate_source("r = str([for (i = [0 : 99]) i]);", limits=Limits(max_string=100))
