"""Evaluation rules of the .cg language (values, scoping, functions, limits)."""

from __future__ import annotations

import math

import pytest

from cgdsl.errors import BudgetError, EvalError
from cgdsl.eval.evaluator import Limits, evaluate_source


def names(text: str, **kw: object) -> dict:
    return evaluate_source(text, "t.cg", **kw).names


def value(expr: str) -> object:
    return names(f"result = {expr};")["result"]


@pytest.mark.parametrize(
    "expr, expected",
    [
        ("1 + 2 * 3", 7.0),
        ("(1 + 2) * 3", 9.0),
        ("-2 ^ 2", -4.0),
        ("2 ^ 3 ^ 2", 512.0),
        ("7 % 3", 1.0),
        ("-7 % 3", -1.0),  # sign of the dividend, as C fmod / OpenSCAD
        ("1e-3 * 1000", 1.0),
        ("10 / 4", 2.5),
        ("1 < 2 && 2 <= 2", True),
        ("!(1 > 2) || false", True),
        ("true ? 1 : 2", 1.0),
        ('"ab" + "cd"', "abcd"),
        ('"abc" < "abd"', True),
        ("[1, 2] == [1, 2]", True),
        ("[1, 2] != [1, 2, 3]", True),
        ("true == 1", False),  # no implicit bool/number conversion
        ("undef == undef", True),
        ("[1, 2] + [10, 20]", (11.0, 22.0)),
        ("[[1, 2], [3, 4]] - [[1, 1], [1, 1]]", ((0.0, 1.0), (2.0, 3.0))),
        ("2 * [1, 2]", (2.0, 4.0)),
        ("[1, 2] / 2", (0.5, 1.0)),
        ("-[1, [2]]", (-1.0, (-2.0,))),
        ("[1, 2, 3] * [4, 5, 6]", 32.0),  # vector * vector = dot product
        ("[[0, -1], [1, 0]] * [1, 0]", (0.0, 1.0)),  # matrix * vector: rotation by 90
        ("[[1, 2], [3, 4]] * [[1, 0], [0, 1]]", ((1.0, 2.0), (3.0, 4.0))),
        ("[1, 2, 3][1]", 2.0),
        ("[1, 2, 3][-1]", 3.0),
        ('"abc"[1]', "b"),
        ("[1, 2, 3].z", 3.0),
        ("[0 : 3]", (0.0, 1.0, 2.0, 3.0)),
        ("[0 : 0.25 : 1]", (0.0, 0.25, 0.5, 0.75, 1.0)),
        ("[3 : -1 : 0]", (3.0, 2.0, 1.0, 0.0)),
        ("[3 : 0]", ()),
        ("[0 : 0.1 : 0.3]", (0.0, 0.1, 0.2, 0.30000000000000004)),
        ("[for (i = [1:4]) if (i % 2 == 0) i * i]", (4.0, 16.0)),
        ("[for (i = [0:1], j = [5:6]) [i, j]]",
         ((0.0, 5.0), (0.0, 6.0), (1.0, 5.0), (1.0, 6.0))),
        ("[for (i = [0:1]) for (j = [0:i]) j]", (0.0, 0.0, 1.0)),
        ('[for (c = "ab") c]', ("a", "b")),
        ("let (a = 2, b = a + 1) a * b", 6.0),
        ("((k, i) -> k * 10 + i)(1, 2)", 12.0),
        ("(x -> y -> x - y)(5)(3)", 2.0),
    ],
)
def test_expressions(expr: str, expected: object) -> None:
    assert value(expr) == expected


def test_numbers_are_floats_and_bools_stay_bools() -> None:
    got = names("a = 3; b = true; c = [1, true];")
    assert type(got["a"]) is float and type(got["b"]) is bool
    assert got["c"] == (1.0, True) and type(got["c"][1]) is bool


def test_short_circuit() -> None:
    # the right side would be an error if evaluated
    assert value("false && (1 / 0 > 0)") is False
    assert value("true || (1 / 0 > 0)") is True
    assert value("true ? 1 : 1 / 0") == 1.0


def test_functions_recursion_defaults_and_hoisting() -> None:
    got = names(
        """
        a = fib(10);                       // functions are hoisted
        function fib(n) = n < 2 ? n : fib(n - 1) + fib(n - 2);
        function even(n) = n == 0 ? true : odd(n - 1);
        function odd(n) = n == 0 ? false : even(n - 1);
        function f(x, y = x * 2) = [x, y];
        b = even(10);
        c = f(1);
        d = f(1, y = 5);
        e = f(y = 3, x = 2);
        """
    )
    assert got["a"] == 55.0 and got["b"] is True
    assert got["c"] == (1.0, 2.0) and got["d"] == (1.0, 5.0) and got["e"] == (2.0, 3.0)


def test_closures_capture_their_scope() -> None:
    got = names(
        """
        function adder(n) = x -> x + n;
        add3 = adder(3);
        r = add3(4);
        sched = (k, i) -> 1 / (4 + k + i);
        s = [for (k = [0:2]) sched(k, 1)];
        """
    )
    assert got["r"] == 7.0
    assert got["s"] == (1 / 5, 1 / 6, 1 / 7)


def test_lambda_gets_its_name_for_messages() -> None:
    with pytest.raises(EvalError, match=r"^sq\(\) takes 1 argument \(2 given\)"):
        evaluate_source("sq = x -> x * x; y = sq(1, 2);")


def test_names_are_immutable() -> None:
    with pytest.raises(EvalError, match="already defined at line 1"):
        evaluate_source("x = 1;\nx = 2;")
    with pytest.raises(EvalError, match="already defined"):
        evaluate_source("function f() = 1;\nf = 2;")


def test_use_before_definition_names_the_line() -> None:
    with pytest.raises(EvalError, match="`x` is used before its definition on line 2"):
        evaluate_source("y = x;\nx = 1;")


def test_let_and_comprehension_scopes_do_not_leak() -> None:
    with pytest.raises(EvalError, match="unknown name `i`"):
        evaluate_source("a = [for (i = [0:2]) i];\nb = i;")
    with pytest.raises(EvalError, match="unknown name `t`"):
        evaluate_source("a = let (t = 1) t;\nb = t;")


def test_shadowing_a_builtin_is_allowed_locally() -> None:
    assert value("let (len = 5) len + 1") == 6.0


def test_conditions_must_be_bool() -> None:
    with pytest.raises(EvalError, match="condition must be a bool, got number 1"):
        evaluate_source("x = 1 ? 2 : 3;")
    with pytest.raises(EvalError, match="`if` condition must be a bool"):
        evaluate_source("x = [for (i = [0:1]) if (i) i];")


@pytest.mark.parametrize(
    "expr, message",
    [
        ("1 / 0", "division by zero"),
        ("1 % 0", "remainder by zero"),
        ("[1, 2] / 0", "division by zero"),
        ("0 ^ -1", "division by zero"),
        ("(-8) ^ (1 / 3)", "cannot raise a negative number"),
        ("10 ^ 400", "number overflow"),
        ("1e300 * 1e300", "number overflow"),
        ("INF - INF", "inf - inf is not a number"),
        ('"a" + 1', "cannot add a string and a number"),
        ("[1, 2] + [1, 2, 3]", "different lengths"),
        ("[1, 2][2]", "index 2 is out of range"),
        ("[1, 2][0.5]", "index must be a whole number"),
        ("3[0]", "cannot index a number"),
        ("[1, 2].z", "needs a vector of at least 3 items"),
        ("1 & 2", "`&` intersects two solids"),
        ("1 < \"a\"", "cannot compare a number and a string"),
        ("[0 : 0 : 3]", "range step must not be 0"),
        ('[0 : "a"]', "range end must be a number"),
        ("[for (i = 3) i]", "`for` needs a list"),
        ("undefined_thing", "unknown name `undefined_thing`"),
        ("len(1, 2)", "len() takes at most 1 positional argument (2 given)"),
    ],
)
def test_evaluation_errors(expr: str, message: str) -> None:
    with pytest.raises(EvalError) as info:
        evaluate_source(f"x = {expr};", "t.cg")
    assert message in info.value.message
    assert info.value.span is not None and info.value.span.file == "t.cg"


def test_recursion_depth_limit_is_a_clear_error() -> None:
    with pytest.raises(EvalError, match="recursion too deep: more than 1000 nested calls"):
        evaluate_source("function f(n) = f(n + 1);\nx = f(0);")
    # a legitimately deep recursion below the limit works
    got = names("function count(n) = n == 0 ? 0 : 1 + count(n - 1);\nx = count(900);")
    assert got["x"] == 900.0


def test_recursion_through_builtins_is_bounded() -> None:
    # recursion that passes through a Python builtin (map) and a lambda each level
    with pytest.raises(EvalError, match="recursion too deep"):
        evaluate_source("function f(n) = map(x -> f(x + 1), [n]);\nx = f(0);")


def test_step_budget_stops_runaway_evaluation() -> None:
    with pytest.raises(BudgetError, match="step budget exhausted"):
        evaluate_source(
            "function f(n) = n == 0 ? 0 : f(n - 1) + f(n - 1);\nx = f(40);",
            limits=Limits(max_steps=200_000),
        )


def test_size_limits() -> None:
    with pytest.raises(BudgetError, match="this range would have more than"):
        evaluate_source("x = [0 : 1e12];")
    with pytest.raises(BudgetError, match="this range would have more than"):
        evaluate_source("x = [0 : 5e-324 : 1];")  # (stop - start) / step overflows to inf
    with pytest.raises(BudgetError, match="comprehension"):
        evaluate_source("x = [for (i = [0:999], j = [0:999]) i];", limits=Limits(max_list=10_000))


def test_unused_expression_statement_warns() -> None:
    result = evaluate_source("1 + 2;\necho(1);", "t.cg")
    assert len(result.warnings) == 1
    assert "not used" in result.warnings[0].message
    assert result.warnings[0].span.line == 1


def test_stats_and_names() -> None:
    result = evaluate_source("function f(n) = n <= 0 ? 0 : f(n - 1);\nx = f(5);")
    assert result.stats["max_depth"] == 6
    assert result.stats["calls"] == 6
    assert result.names["x"] == 0.0
    assert math.isfinite(result.stats["seconds"])


def test_script_file_with_byte_order_mark(tmp_path) -> None:
    from cgdsl.eval.evaluator import evaluate_file

    path = tmp_path / "bom.cg"
    path.write_bytes("\ufeffx = 1;\n".encode())
    assert evaluate_file(path).names["x"] == 1.0


def test_transform_chain_binding() -> None:
    got = names(
        """
        x = 5;
        function pair(a, b) = [a, b];
        function place(obj, at = 0) = [obj, at];
        p = pair(1) x;                 // next positional argument
        q = place(at = 2) x;           // first parameter not given by name
        r = pair(1) pair(2) x;         // chains nest to the right
        """
    )
    assert got["p"] == (1.0, 5.0)
    assert got["q"] == (5.0, 2.0)
    assert got["r"] == (1.0, (2.0, 5.0))


def test_calling_a_name_that_hides_a_builtin_explains_why() -> None:
    with pytest.raises(EvalError) as info:
        evaluate_source("x = 1;\nlen = 3;\ny = len([1]);", "t.cg")
    assert info.value.message == "`len` is not a function (it is a number)"
    assert info.value.hint == "the name `len` defined on line 2 hides the builtin `len`; rename it"
