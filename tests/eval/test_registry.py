"""The builtin registry contract: signature reading, type conversion, errors, members."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path
from typing import Any, Literal

import numpy as np
import pytest

from cgdsl.errors import CgdslWarning, EvalError, ImportFailed, ParameterError
from cgdsl.eval.builtins import load_domains
from cgdsl.eval.evaluator import evaluate_source
from cgdsl.eval.registry import BUILTINS, Ctx, Function, InternalError, builtin, member
from cgdsl.eval.values import Record
from cgdsl.model import Polygon


@builtin("_t_poly")
def _t_poly(ctx: Ctx, points: list, closed: bool = False) -> Polygon:
    return Polygon(ctx.points(points, "points"), closed)


@builtin("_t_sig", aliases=("_t_sig_alias",))
def _t_sig(
    ctx: Ctx,
    poly: Polygon,
    levels: int = 3,
    tol: float | None = None,
    mode: Literal["edge-only", "edge-and-corner"] = "edge-only",
) -> Any:
    return [type(levels).__name__, levels, tol, mode, poly.closed]


@builtin("_t_var")
def _t_var(ctx: Ctx, first: float, *rest: float, **options: Any) -> dict:
    return {"first": first, "rest": list(rest), "options": options}


@builtin("_t_floats")
def _t_floats(ctx: Ctx, values: list[float]) -> np.ndarray:
    return np.asarray(values) * 2


@builtin("_t_apply")
def _t_apply(ctx: Ctx, fn: Function, x: float) -> Any:
    return ctx.call(fn, x, 10)


@builtin("_t_kernel")
def _t_kernel(ctx: Ctx, mu: float) -> float:
    if mu > 0.5:
        warnings.warn(f"mu = {mu} lies outside the G1 region", CgdslWarning, stacklevel=2)
    if mu >= 1:
        raise ParameterError(f"mu must be < 1 (edge 3: {mu})")
    return mu


@builtin("_t_crash")
def _t_crash(ctx: Ctx) -> None:
    raise ValueError("boom")


@builtin("_t_resolve")
def _t_resolve(ctx: Ctx, path: str) -> str:
    return str(ctx.resolve(path))


class _Curve:
    """A non-model Python value with script members."""

    __cg_members__ = ("degree", "at", "scaled")

    def __init__(self, degree: int):
        self.degree = degree
        self._hidden = 1

    def at(self, t: float) -> float:
        return t * self.degree

    def scaled(self, ctx: Ctx, k: float) -> _Curve:
        ctx.warn("scaling")
        return _Curve(int(self.degree * k))


@builtin("_t_curve")
def _t_curve(ctx: Ctx, degree: int) -> _Curve:
    return _Curve(degree)


@member(Polygon, "count", property=True)
def _poly_count(ctx: Ctx, poly: Polygon) -> int:
    return len(poly.points)


@member(Polygon, "shifted")
def _poly_shifted(ctx: Ctx, poly: Polygon, dx: float = 0.0) -> Polygon:
    return Polygon(poly.points + np.array([dx, 0.0]), poly.closed)


@pytest.fixture(autouse=True, scope="module")
def _unregister_test_builtins():
    """Leave the registry as other test modules expect it."""
    yield
    for name in [n for n in BUILTINS if n.startswith("_t_")]:
        del BUILTINS[name]
    from cgdsl.eval.registry import MEMBERS

    for name in ("count", "shifted"):
        MEMBERS.get(Polygon, {}).pop(name, None)


def run(src: str) -> dict:
    return evaluate_source(src, "r.cg").names


def err(src: str) -> EvalError:
    with pytest.raises(EvalError) as info:
        evaluate_source(src, "r.cg")
    return info.value


P = "p = _t_poly([[0, 0], [1, 0], [1, 1]], true);\n"


def test_signature_defaults_and_conversion() -> None:
    got = run(P + "a = _t_sig(p);\nb = _t_sig(p, 4, tol = 0.5, mode = \"edge-and-corner\");")
    # int annotation: the function receives a Python int; results come back as floats
    assert got["a"] == ("int", 3.0, None, "edge-only", True)
    assert got["b"] == ("int", 4.0, 0.5, "edge-and-corner", True)
    assert run(P + "c = _t_sig_alias(p);")["c"] == got["a"]


def test_unknown_named_argument_hint() -> None:
    e = err(P + "q = _t_sig(p, levls = 4);")
    assert e.message == "_t_sig() has no parameter `levls`"
    assert e.hint == "did you mean `levels`?"
    assert (e.span.line, e.span.column) == (2, 15)


def test_missing_and_surplus_arguments() -> None:
    e = err("q = _t_sig();")
    assert e.message == "_t_sig() missing argument `poly`"
    assert e.hint == "usage: _t_sig(poly, levels=3, tol=undef, mode=\"edge-only\")"
    e = err(P + "q = _t_sig(p, 1, 2, \"edge-only\", 5);")
    assert e.message == "_t_sig() takes at most 4 positional arguments (5 given)"
    assert e.span.column == 34  # at the surplus argument
    e = err(P + "q = _t_sig(p, 1, levels = 2);")
    assert e.message == "_t_sig(): argument `levels` given twice"


@pytest.mark.parametrize(
    "call, message",
    [
        ("_t_sig(1)", "_t_sig(): argument `poly` must be Polygon, got number 1"),
        ("_t_sig(p, 2.5)", "_t_sig(): argument `levels` must be integer, got number 2.5"),
        ("_t_sig(p, true)", "_t_sig(): argument `levels` must be integer, got bool true"),
        ("_t_sig(p, tol = \"x\")", "_t_sig(): argument `tol` must be number or undef, "
                                   "got string \"x\""),
        ("_t_sig(p, mode = \"edge\")", "_t_sig(): argument `mode` must be one of "
                                       "\"edge-only\", \"edge-and-corner\", got string \"edge\""),
        ("_t_poly([[0, 0]], 1)", "_t_poly(): argument `closed` must be bool, got number 1"),
        ("_t_floats([1, \"a\"])", "_t_floats(): argument `values` must be list of number, "
                                  "got list [1, \"a\"]"),
        ("_t_apply(3, 1)", "_t_apply(): argument `fn` must be function, got number 3"),
        ("_t_var(\"a\")", "_t_var(): argument `first` must be number, got string \"a\""),
        ("_t_var(1, 2, \"c\")", "_t_var(): argument `rest[1]` must be number, got string \"c\""),
    ],
)
def test_type_errors_name_parameter_expected_and_given(call: str, message: str) -> None:
    e = err(P + f"q = {call};")
    assert e.message == message
    assert e.span.line == 2


def test_literal_choice_hint() -> None:
    e = err(P + "q = _t_sig(p, mode = \"edge-and-corners\");")
    assert e.hint == "did you mean `edge-and-corner`?"


def test_var_args_var_kwargs_and_dict_results_become_records() -> None:
    got = run("r = _t_var(1, 2, 3, tol = 0.1, name = \"x\");\n"
              "a = r.first; b = r.rest; c = r.options.name;")
    assert isinstance(got["r"], Record)
    assert got["a"] == 1.0 and got["b"] == (2.0, 3.0) and got["c"] == "x"


def test_numpy_results_become_tuples_of_floats() -> None:
    got = run("a = _t_floats([1, 2]);")
    assert got["a"] == (2.0, 4.0) and all(type(v) is float for v in got["a"])


def test_function_arguments_and_ctx_call() -> None:
    got = run("a = _t_apply((x, y) -> x * y, 3);\nfunction g(x, y) = x - y;\n"
              "b = _t_apply(g, 3);\nc = _t_apply(max, 3);")
    assert got["a"] == 30.0 and got["b"] == -7.0 and got["c"] == 10.0


def test_kernel_errors_and_warnings_get_the_call_span() -> None:
    result = evaluate_source("a = _t_kernel(0.75);", "r.cg")
    [w] = result.warnings
    assert w.message == "_t_kernel(): mu = 0.75 lies outside the G1 region"
    assert (w.span.line, w.span.column, w.span.end_column) == (1, 5, 20)
    with pytest.raises(ParameterError) as info:
        evaluate_source("x = 1;\na = _t_kernel(2);", "r.cg")
    assert info.value.message == "_t_kernel(): mu must be < 1 (edge 3: 2.0)"
    assert (info.value.span.line, info.value.span.column) == (2, 5)


def test_non_cgdsl_exception_is_an_internal_error_at_the_call(monkeypatch) -> None:
    monkeypatch.delenv("CGDSL_DEBUG", raising=False)
    with pytest.raises(InternalError) as info:
        evaluate_source("x = 1;\n_t_crash();", "r.cg")
    assert info.value.message == "_t_crash(): internal error: ValueError: boom"
    assert info.value.span.line == 2


def test_cg_members_on_python_values() -> None:
    result = evaluate_source("c = _t_curve(3);\na = c.degree;\nb = c.at(2);\n"
                             "d = c.scaled(2).degree;", "r.cg")
    assert result.names["a"] == 3.0 and result.names["b"] == 6.0 and result.names["d"] == 6.0
    assert [w.message for w in result.warnings] == ["_Curve.scaled(): scaling"]
    e = err("c = _t_curve(3);\na = c._hidden;")
    assert e.message == "_Curve has no member `_hidden`"
    e = err("c = _t_curve(3);\na = c.degre;")
    assert e.hint == "did you mean `degree`?"
    e = err("c = _t_curve(3);\na = c.at(\"x\");")
    assert e.message == "_Curve.at(): argument `t` must be number, got string \"x\""


def test_registered_members_on_model_classes() -> None:
    got = run(P + "n = p.count;\nq = p.shifted(dx = 2).points;")
    assert got["n"] == 3.0
    assert got["q"][0] == (2.0, 0.0)


def test_ctx_points_checks_shape_and_finiteness() -> None:
    e = err("p = _t_poly([[0, 0], [1, 1, 1]]);")
    assert e.message == ("_t_poly(): `points` must be a list of 2D or 3D points; item 1 is "
                         "[1, 1, 1] (point 0 has 2 coordinates)")
    e = err("p = _t_poly([[0, 0], 5]);")
    assert "item 1 is 5 (number)" in e.message
    e = err("p = _t_poly([[0, 0], [true, 1]]);")  # numpy would take true for 1
    assert "item 1 is [true, 1] (it holds bool true)" in e.message
    e = err("p = _t_poly([[0, 0, 0, 0], [1, 1, 1, 1]]);")
    assert "item 0 is [0, 0, 0, 0] (4 numbers)" in e.message
    e = err("p = _t_poly([[0, 0], [1, INF]]);")
    assert e.message == "_t_poly(): `points`: point 1 is not finite ([1.0, inf])"
    e = err("p = _t_poly([]);")
    assert e.message == "_t_poly(): `points` is an empty list"


def test_ctx_resolve_is_confined(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "cage.obj").write_text("v 0 0 0\n")
    result = evaluate_source('a = _t_resolve("sub/cage.obj");', "r.cg", root=tmp_path)
    assert result.names["a"] == str((tmp_path / "sub" / "cage.obj").resolve())
    for bad in ("../x.obj", "/etc/passwd", "sub/../../x.obj"):
        with pytest.raises(ImportFailed):
            evaluate_source(f'a = _t_resolve("{bad}");', "r.cg", root=tmp_path)
    with pytest.raises(ImportFailed, match="no such file: sub/none.obj"):
        evaluate_source('a = _t_resolve("sub/none.obj");', "r.cg", root=tmp_path)


def test_registering_a_name_twice_from_another_function_fails() -> None:
    def other(ctx: Ctx) -> None:
        return None

    with pytest.raises(ValueError, match="already registered"):
        builtin("_t_poly")(other)
    assert BUILTINS["_t_poly"].fn is _t_poly


def test_domain_loader_skips_missing_but_surfaces_broken_modules(tmp_path: Path,
                                                                 monkeypatch) -> None:
    pkg = tmp_path / "fakepkg_registry"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "good.py").write_text("LOADED = True\n")
    (pkg / "broken.py").write_text("import module_that_does_not_exist_xyz\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert load_domains("fakepkg_registry", ["good", "absent"]) == ["good"]
    with pytest.raises(ImportError):
        load_domains("fakepkg_registry", ["broken"])
    for name in [m for m in sys.modules if m.startswith("fakepkg_registry")]:
        del sys.modules[name]


def test_constants() -> None:
    from cgdsl.eval.registry import CONSTANTS, constant

    constant("_T_GOLDEN", (1 + 5 ** 0.5) / 2)
    try:
        assert run("g = _T_GOLDEN * 2;")["g"] == pytest.approx(1 + 5 ** 0.5)
        constant("_T_GOLDEN", (1 + 5 ** 0.5) / 2)  # same value again: fine
        with pytest.raises(ValueError, match="already defined"):
            constant("_T_GOLDEN", 2)
        assert run("p = PI; e = E;") == {"p": pytest.approx(3.141592653589793),
                                         "e": pytest.approx(2.718281828459045)}
    finally:
        del CONSTANTS["_T_GOLDEN"]


def test_unresolvable_annotations_warn_the_developer() -> None:
    def _t_unres(ctx: Ctx, x: NotDefinedAnywhere) -> None:  # noqa: F821
        return None

    with pytest.warns(RuntimeWarning, match="cannot resolve annotations of x"):
        builtin("_t_unres")(_t_unres)
    assert run("x = _t_unres(1);")["x"] is None

    # a Ctx known only locally does not matter; the other annotations are still checked
    def _t_local(ctx: LocalCtx, n: int) -> int:  # noqa: F821
        return n

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        builtin("_t_local")(_t_local)
    assert err("x = _t_local(1.5);").message == (
        "_t_local(): argument `n` must be integer, got number 1.5")


def test_huge_array_results_are_refused_not_materialized() -> None:
    from cgdsl.errors import BudgetError
    from cgdsl.eval.evaluator import Limits

    @builtin("_t_zeros")
    def _t_zeros(ctx: Ctx, n: int) -> np.ndarray:
        return np.zeros((n, 3))

    with pytest.raises(BudgetError, match="the result has 100 items, too many for a script"):
        evaluate_source("x = _t_zeros(100);", limits=Limits(max_list=50))
    assert len(evaluate_source("x = _t_zeros(50);", limits=Limits(max_list=50)).names["x"]) == 50


def test_model_member_table() -> None:
    from cgdsl.kernel.subdivision.topology import topology_from_faces
    from cgdsl.model import ControlMesh, frozen_array

    @builtin("_t_mesh")
    def _t_mesh(ctx: Ctx, mixed: bool) -> ControlMesh:
        faces = [[0, 1, 2], [0, 2, 3, 4]] if mixed else [[0, 1, 2, 3]]
        n = 5 if mixed else 4
        verts = frozen_array(np.arange(3 * n, dtype=float).reshape(n, 3))
        return ControlMesh(verts, topology_from_faces(faces=faces))

    got = run("a = _t_mesh(true).faces; b = _t_mesh(false).faces;\n"
              "v = _t_mesh(false).vertices[1]; e = len(_t_mesh(false).edges);\n"
              "c = _t_mesh(false).closed;")
    assert got["a"] == ((0.0, 1.0, 2.0), (0.0, 2.0, 3.0, 4.0))
    assert got["b"] == ((0.0, 1.0, 2.0, 3.0),)
    assert got["v"] == (3.0, 4.0, 5.0) and got["e"] == 4.0 and got["c"] is False
