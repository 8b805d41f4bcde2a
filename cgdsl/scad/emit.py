"""Emit readable .cg text for an OpenSCAD program (see docs/openscad.md, "from-scad").

How OpenSCAD's statements become cgdsl's immutable values:

* a module is a function returning geometry; its children come as a trailing
  ``children = [...]`` list argument (``children()`` is ``union(children)``,
  ``children(i)`` is ``children[i]``, ``$children`` is ``len(children)``); modules defined
  inside modules are lifted to the file with the enclosing names they use as parameters;
* a block's statements are an implicit ``union``; ``for`` statements are
  ``union([for (...) ...])``; ``if`` without ``else`` is a guarded value;
* a scope's assignments become ``let`` bindings (top level: names) in source order, the
  last value of a name reassigned in one scope winning (OpenSCAD's rule);
* ``$fn/$fa/$fs`` are the names ``fn/fa/fs``, passed to primitives and, by name, to every
  module (OpenSCAD's dynamic scope): only when the program uses them;
* ``color``/``render`` keep their child (no colour in cgdsl meshes), ``%`` and ``*``
  drop it, ``#`` keeps it;
* ``use``/``include`` splice the library file's definitions (include: all statements);
* the top-level geometry is ``model``, exported as NAME.stl (2D: NAME.dxf).

Everything cgdsl has no form for is refused with FILE:LINE:COL naming the construct.
Only builtins present in cgdsl's registry (read at translation time) are emitted; OpenSCAD's
sphere/circle/square/lookup come from the .cg helpers of :mod:`cgdsl.scad.prelude`.

Must not import lark, cgdsl.grammar, cgdsl.kernel or cgdsl.geometry (the registry of
cgdsl.eval is read for names only).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from cgdsl.errors import Span
from cgdsl.scad import syntax as s
from cgdsl.scad.doc import POSTFIX, CallD, CompD, D, LetD, ListD, T, render
from cgdsl.scad.expressions import (
    ADD,
    COND,
    MUL,
    NEG,
    NOT,
    OR,
    Expressions,
    num_text,
    paren,
    string_text,
)
from cgdsl.scad.parser import parse_scad
from cgdsl.scad.prelude import DEPENDS, HELPERS
from cgdsl.scad.scopes import SPECIAL, VIEWPORT, Analysis, Ctx, DefInfo, Part, sub_stmts, walk_exprs
from cgdsl.scad.syntax import TranslateError

__all__ = ["translate_source", "translate_file", "Translation"]

#: OpenSCAD modules and their positional parameters
_MODULE_PARAMS: dict[str, tuple[str, ...]] = {
    "cube": ("size", "center"),
    "sphere": ("r",),
    "cylinder": ("h", "r1", "r2", "center"),
    "circle": ("r",),
    "square": ("size", "center"),
    "polygon": ("points", "paths", "convexity"),
    "polyhedron": ("points", "faces", "convexity"),
    "translate": ("v",),
    "rotate": ("a", "v"),
    "scale": ("v",),
    "mirror": ("v",),
    "multmatrix": ("m",),
    "color": ("c", "alpha"),
    "render": ("convexity",),
    "offset": ("r", "delta", "chamfer"),
    "linear_extrude": ("height", "center", "convexity", "twist", "slices", "scale"),
    "rotate_extrude": ("angle", "convexity"),
    "text": ("text", "size", "font", "halign", "valign", "spacing", "direction", "language",
             "script"),
    "import": ("file", "convexity", "layer", "origin", "scale"),
    "surface": ("file", "center", "invert", "convexity"),
    "projection": ("cut",),
    "resize": ("newsize", "auto"),
    "minkowski": ("convexity",),
    "hull": (),
    "union": (),
    "difference": (),
    "intersection": (),
    "group": (),
}
_MESH_FORMATS = {".stl", ".off", ".obj", ".3mf"}


@dataclass
class Translation:
    text: str
    dim: int | None
    helpers: list[str]


class Emitter(Analysis, Expressions):
    def __init__(self, file: str, builtins: set[str], base_dir: Path | None,
                 out_dir: Path | None):
        self.file = file
        self.builtins = builtins
        self.base_dir = base_dir
        self.out_dir = out_dir
        self.helpers: set[str] = set()
        self.defs: list[DefInfo] = []
        self.file_defs: dict[tuple[str, str], DefInfo] = {}
        self.counter = 0
        self.uses_special: set[str] = set()
        self.uses_t = False
        self.all_vars: set[str] = set()
        self.notes: list[str] = []
        self.bool_vars: set[str] = set()

    # ------------------------------------------------------------------ program
    def program(self, stmts: tuple[s.Stmt, ...], stem: str) -> Translation:
        stmts = self.expand_uses(stmts, self.base_dir)
        root = [st for st in self._flat(stmts) if isinstance(st, s.Instance) and "!" in
                st.modifiers]
        self.collect(stmts, None)
        self.plan()
        ctx = Ctx(None, {}, top=True)
        lines: list[str] = []
        assigned = self._assignments(stmts)
        for name, (_first, value) in assigned.items():
            target = name if name.startswith("$") else self.var(name)
            if name in VIEWPORT:
                lines.append(f"// {name} (the viewer's camera) has no meaning here: dropped")
                continue
            # a literal at the top level is a parameter, as for OpenSCAD's -D and Customizer
            head = "param " if not name.startswith("$") and _literal(value) else ""
            lines.append(f"{head}{target} = "
                         f"{render(self.expr(value, ctx), len(head + target) + 3)};")
        defs_text = [self.definition(d) for d in self.defs]
        parts: list[Part] = []
        body: list[str] = []
        for st in (root[:1] if root else stmts):
            if isinstance(st, (s.Assign, s.ModuleDef, s.FunctionDef)):
                continue
            if isinstance(st, s.Instance) and st.name in ("echo", "assert") and not root:
                stmt = self.echo_stmt(st, ctx)
                if stmt:
                    body.append(stmt)
                parts.extend(self.parts_of(st.children, ctx))
                continue
            parts.extend(self.part(st, ctx))
        model = self.combine([], parts)
        dim = self.dim_of(parts)
        out = [f"// translated from {stem}.scad by `cgdsl from-scad`", ""]
        helpers = self._helper_order()
        for h in helpers:
            out.append(HELPERS[h])
            out.append("")
        out.extend(lines)
        if lines:
            out.append("")
        for text in defs_text:
            out.append(text)
            out.append("")
        out.extend(body)
        if model is not None:
            ext = "dxf" if dim == 2 else "stl"
            out.append(f"model = {render(model, 8)};")
            out.append(f'export(model, "{stem}.{ext}");')
        else:
            out.append("// the program makes no geometry")
        return Translation("\n".join(out).rstrip() + "\n", dim, helpers)

    def _helper_order(self) -> list[str]:
        need: set[str] = set()
        todo = list(self.helpers)
        while todo:
            h = todo.pop()
            if h not in need:
                need.add(h)
                todo.extend(DEPENDS.get(h, ()))
        return [h for h in HELPERS if h in need]

    def _flat(self, stmts: Iterable[s.Stmt]) -> Iterator[s.Stmt]:
        for st in stmts:
            yield st
            if not isinstance(st, (s.ModuleDef, s.FunctionDef)):
                yield from self._flat(sub_stmts(st))

    def _assignments(self, stmts: Iterable[s.Stmt]) -> dict[str, tuple[s.Assign, s.Expr]]:
        """Assignments of one scope: first position, last value (OpenSCAD's rule)."""
        out: dict[str, tuple[s.Assign, s.Expr]] = {}
        for st in stmts:
            if isinstance(st, s.Assign):
                if st.name in out:
                    out[st.name] = (out[st.name][0], st.value)
                else:
                    out[st.name] = (st, st.value)
        return out

    # ------------------------------------------------------------------ definitions
    def definition(self, d: DefInfo) -> str:
        node = d.node
        ctx = Ctx(d, {})
        params = []
        for p in node.params:
            if p.name in SPECIAL and d.kind == "module" and p.default is not None:
                d.special_defaults[p.name] = p.default
                continue
            if p.name.startswith("$") and d.kind == "module" and p.default is None:
                continue  # `module m($fn)`: the caller's $fn holds anyway
            if p.name.startswith("$"):
                raise self.refuse(f"the special parameter `{p.name}` of `{d.name}`", p.span)
            text = self.var(p.name)
            if p.default is not None:
                text += " = " + self.expr(p.default, ctx).flat()
            params.append(text)
        params.extend(self.var(x) for x in d.extras)
        if isinstance(node, s.FunctionDef):
            body = self.expr(node.body, ctx)
            head = f"function {d.cg}({', '.join(params)}) ="
            return head + "\n    " + render(body, 4) + ";"
        if d.children:
            params.append("children = []")
        params.extend(f"{SPECIAL[k][0]} = undef" for k in sorted(d.special_defaults))
        group = self.group(node.body, ctx)
        d.dim = self.dim_of(group[1]) if group[1] else 3
        body = self.combine(*group)
        if body is not None and d.special_defaults:
            # `module m(..., $fn = 100)`: 100 unless the call says `$fn = ...`
            body = LetD([(k, T(f"is_undef({SPECIAL[k][0]}) ? "
                              f"{paren(self.expr(v, ctx), COND)} : {SPECIAL[k][0]}", COND))
                         for k, v in sorted(d.special_defaults.items())], body)
        if body is None:
            # only echo/assert or background (`%`) parts: calls of it add nothing
            return (f"// `{d.name}` makes no geometry (its calls are left out)\n"
                    f"function {d.cg}({', '.join(params)}) = undef;")
        head = f"function {d.cg}({', '.join(params)}) ="
        return head + "\n    " + render(body, 4) + ";"

    # ------------------------------------------------------------------ statements
    def group(self, stmts: tuple[s.Stmt, ...], ctx: Ctx) -> tuple[list[tuple[str, D]],
                                                                   list[Part]]:
        """A scope's bindings and parts."""
        bindings: list[tuple[str, D]] = []
        inner = ctx
        for name, (_first, value) in self._assignments(stmts).items():
            if name in VIEWPORT:
                continue
            target = name if name.startswith("$") else self.var(name)
            bindings.append((target, self.expr(value, inner)))
        parts: list[Part] = []
        for st in stmts:
            if isinstance(st, (s.Assign, s.ModuleDef, s.FunctionDef)):
                continue
            if isinstance(st, s.Instance) and st.name in ("echo", "assert"):
                call = self.echo_call(st, inner)
                if call is not None:
                    bindings.append((self.temp(st.name), call))
                parts.extend(self.parts_of(st.children, inner))
                continue
            parts.extend(self.part(st, inner))
        return bindings, parts

    def parts_of(self, stmts: tuple[s.Stmt, ...], ctx: Ctx) -> list[Part]:
        bindings, parts = self.group(stmts, ctx)
        if bindings and parts:
            return [Part(self.combine(bindings, parts), self.dim_of(parts))]  # type: ignore
        return parts

    def combine(self, bindings: list[tuple[str, D]], parts: list[Part]) -> D | None:
        if not parts:
            return None
        if len(parts) == 1:
            body = parts[0].doc
        elif any(p.guard for p in parts):
            # parts that may be empty (`if` without `else`) are added one by one
            plain = [p for p in parts if p.guard is None]
            steps: list[tuple[str, D]] = []
            acc: str | None = None
            if plain:
                acc = self.temp("u")
                steps.append((acc, plain[0].doc if len(plain) == 1 else
                              CallD("union", [(None, p.doc) for p in plain])))
            for p in parts:
                if p.guard is None:
                    continue
                cond, inner = p.guard
                nxt = self.temp("u")
                added = CallD("union", [(None, T(acc)), (None, inner.doc)]) if acc else inner.doc
                if acc is not None and not plain:
                    added = T(f"is_undef({acc}) ? {paren(inner.doc, COND)} : "
                              f"{paren(added, COND)}", COND)
                steps.append((nxt, T(f"{paren(cond, OR)} ? {paren(added, COND)} : "
                                     f"{acc or 'undef'}", COND)))
                acc = nxt
            body = LetD(steps, T(acc or "undef"))
        else:
            body = CallD("union", [(None, p.doc) for p in parts])
        if bindings:
            return LetD(bindings, body)
        return body

    def dim_of(self, parts: list[Part]) -> int | None:
        dims = {p.dim for p in parts if p.dim is not None}
        if len(dims) == 1:
            return dims.pop()
        return 3 if 3 in dims else None

    def single(self, stmts: tuple[s.Stmt, ...], ctx: Ctx, span: Span, what: str) -> Part:
        bindings, parts = self.group(stmts, ctx)
        if not parts:
            raise self.refuse(f"`{what}` without children", span,
                              "OpenSCAD makes nothing of it; remove it")
        if len(parts) == 1 and not bindings:
            return parts[0]
        doc = self.combine(bindings, parts)
        assert doc is not None
        return Part(doc, self.dim_of(parts))

    def operands(self, stmts: tuple[s.Stmt, ...], ctx: Ctx) -> tuple[list[tuple[str, D]],
                                                                      list[Part]]:
        """The children of a boolean, one operand per child statement."""
        return self.group(stmts, ctx)

    def part(self, st: s.Stmt, ctx: Ctx) -> list[Part]:
        if isinstance(st, s.Block):
            return self.parts_of(st.body, ctx)
        if isinstance(st, s.IfStmt):
            if st.modifiers and st.modifiers.strip("#") :
                if "*" in st.modifiers or "%" in st.modifiers:
                    return []
            cond = self.condition(st.cond, ctx)
            then = self.parts_of(st.then, ctx)
            other = self.parts_of(st.other, ctx) if st.other is not None else []
            t_doc = self.combine([], then)
            o_doc = self.combine([], other)
            if t_doc is None and o_doc is None:
                return []
            dim = self.dim_of(then + other)
            if t_doc is not None and o_doc is not None:
                return [Part(T(f"{paren(cond, OR)} ? {paren(t_doc, COND)} : "
                               f"{paren(o_doc, COND)}", COND), dim)]
            if t_doc is None:
                cond = T(f"!{paren(cond, NEG)}", NOT)
                t_doc, then = o_doc, other
            inner = Part(t_doc, dim)  # type: ignore[arg-type]
            return [Part(T(f"{paren(cond, OR)} ? {paren(t_doc, COND)} : undef", COND),  # type: ignore[arg-type]
                         dim, (cond, inner))]
        if isinstance(st, s.UseStmt):
            raise self.refuse(f"`{st.kind} <{st.path}>` inside a block", st.span,
                              "move it to the top level of the file")
        if not isinstance(st, s.Instance):
            return []
        if "*" in st.modifiers or "%" in st.modifiers:
            return []
        part = self.instance(st, ctx)
        if part is None:
            return []
        # `$fn = 8` on an instance holds for everything evaluated inside it
        user = self.resolve("module", st.name, ctx.owner)
        own = set(user.special_defaults) if user is not None else set()
        dyn = [(a.name, self.expr(a.value, ctx)) for a in st.args
               if a.name is not None and a.name.startswith("$") and a.name not in own]
        if dyn:
            if part.guard is not None:
                cond, inner = part.guard
                wrapped = Part(LetD(dyn, inner.doc), inner.dim)  # type: ignore[arg-type]
                part = Part(T(f"{paren(cond, OR)} ? {paren(wrapped.doc, COND)} : undef",
                              COND), wrapped.dim, (cond, wrapped))
            else:
                part = Part(LetD(dyn, part.doc), part.dim)  # type: ignore[arg-type]
        return [part]

    # ------------------------------------------------------------------ instances
    def bind(self, st: s.Instance, names: tuple[str, ...], ctx: Ctx) -> dict[str, s.Expr]:
        out: dict[str, s.Expr] = {}
        i = 0
        for a in st.args:
            if a.name is None:
                if i < len(names):
                    out[names[i]] = a.value
                i += 1
            elif not a.name.startswith("$"):
                out[a.name] = a.value
        return out

    def fn_args(self, ctx: Ctx) -> list[tuple[str | None, D]]:
        return []  # $fn/$fa/$fs are dynamic in cgdsl too: the builtins read them

    @staticmethod
    def _nonzero_literal(v: s.Expr) -> bool:
        return isinstance(v, s.Vector) and all(isinstance(i, s.Num) for i in v.items) and \
            any(i.value != 0 for i in v.items if isinstance(i, s.Num))

    def apply(self, head: str, args: list[tuple[str | None, D]], child: Part,
              dim: int | None = None, explicit: bool = False) -> Part:
        """``head(args) child`` (pushing a guard outwards)."""
        if child.guard is not None:
            cond, inner = child.guard
            applied = self.apply(head, args, inner, dim, explicit)
            return Part(T(f"{paren(cond, OR)} ? {paren(applied.doc, COND)} : undef", COND),
                        applied.dim, (cond, applied))
        out_dim = child.dim if dim is None else dim
        if child.doc.name_led() and not explicit:
            return Part(CallD(head, args, child.doc), out_dim)
        return Part(CallD(head, [(None, child.doc)] + args
                          if head in ("linear_extrude", "rotate_extrude", "offset")
                          else args + [(None, child.doc)]), out_dim)

    def instance(self, st: s.Instance, ctx: Ctx) -> Part | None:
        name = st.name
        user = self.resolve("module", name, ctx.owner)
        if user is not None:
            return self.user_call(user, st, ctx)
        e = lambda x: self.expr(x, ctx)  # noqa: E731
        if name in ("union", "group"):
            bindings, parts = self.group(st.children, ctx)
            doc = self.combine(bindings, parts)
            return Part(doc, self.dim_of(parts)) if doc is not None else None
        if name in ("difference", "intersection", "hull", "minkowski"):
            if name == "minkowski" and name not in self.builtins:
                raise self.refuse("`minkowski`", st.span, "cgdsl has no Minkowski sum yet")
            bindings, parts = self.operands(st.children, ctx)
            if not parts:
                return None
            if len(parts) == 1 and name != "hull":
                p = parts[0]
                return Part(LetD(bindings, p.doc), p.dim) if bindings else p
            if any(p.guard for p in parts[1:]) or parts[0].guard:
                raise self.refuse(f"`{name}` with an `if` child that may be empty",
                                  st.span)
            dim = self.dim_of(parts)
            if name == "hull" and dim == 2 and not self._hull_2d():
                raise self.refuse("`hull` of 2D shapes", st.span,
                                  "cgdsl's hull takes solids and 3D points")
            doc: D = CallD(name, [(None, p.doc) for p in parts])
            if bindings:
                doc = LetD(bindings, doc)
            return Part(doc, dim)
        if name in ("translate", "scale", "mirror", "multmatrix"):
            key = {"translate": "v", "scale": "v", "mirror": "v", "multmatrix": "m"}[name]
            args = self.bind(st, _MODULE_PARAMS[name], ctx)
            if key not in args:
                raise self.refuse(f"`{name}` without its `{key}` argument", st.span)
            child = self.single(st.children, ctx, st.span, name)
            return self.apply(name, [(None, e(args[key]))], child)
        if name == "rotate":
            args = self.bind(st, ("a", "v"), ctx)
            if "a" not in args:
                raise self.refuse("`rotate` without an angle", st.span)
            child = self.single(st.children, ctx, st.span, name)
            rargs: list[tuple[str | None, D]] = [(None, e(args["a"]))]
            if "v" in args:
                rargs.append((None, e(args["v"])))
                if not self._nonzero_literal(args["v"]):
                    self.helpers.add("scad_rotate")
                    return self.apply("scad_rotate", rargs, child, explicit=True)
            return self.apply("rotate", rargs, child)
        if name in ("color", "render"):
            bindings, parts = self.group(st.children, ctx)
            doc = self.combine(bindings, parts)
            return Part(doc, self.dim_of(parts)) if doc is not None else None
        if name == "linear_extrude":
            args = self.bind(st, _MODULE_PARAMS[name], ctx)
            if "file" in args:
                raise self.refuse("`linear_extrude(file = ...)`", st.span)
            child = self.single(st.children, ctx, st.span, name)
            largs: list[tuple[str | None, D]] = [
                ("height", e(args["height"]) if "height" in args else T("100"))]
            for k in ("center", "scale", "twist"):
                if k in args:
                    largs.append((k, e(args[k])))
            # side quads that are not planar (a twist, or unequal x/y scales) are split
            # along OpenSCAD's diagonals by the scad_extrude helper
            scale_arg = args.get("scale")
            twisted = ("twist" in args and not (isinstance(args["twist"], s.Num)
                                                and args["twist"].value == 0)) or (
                scale_arg is not None and not isinstance(scale_arg, s.Num) and not (
                    isinstance(scale_arg, s.Vector) and len(scale_arg.items) == 2
                    and all(isinstance(i, s.Num) for i in scale_arg.items)
                    and scale_arg.items[0].value == scale_arg.items[1].value))
            if twisted:
                # scad_extrude takes OpenSCAD's slices (segments between bottom and top)
                self.helpers.add("scad_extrude")
                if "slices" in args:
                    largs.append(("slices", e(args["slices"])))
                    return Part(CallD("scad_extrude", [(None, child.doc)] + largs), 3)
                prof = self.temp("profile")
                if "twist" in args:
                    self.helpers.add("scad_twist_slices")
                    largs.append(("slices", CallD("scad_twist_slices", [
                        (None, T(prof)), (None, e(args["twist"])),
                        (None, T("$fn")), (None, T("$fa")), (None, T("$fs"))])))
                else:
                    self.helpers.add("scad_scale_slices")
                    largs.append(("slices", CallD("scad_scale_slices", [
                        (None, T(prof)), (None, e(args["scale"])), (None, largs[0][1]),
                        (None, T("$fn")), (None, T("$fs"))])))
                return Part(LetD([(prof, child.doc)], CallD(
                    "scad_extrude", [(None, T(prof))] + largs)), 3)
            if "slices" in args:
                # cgdsl's slices are the layers between bottom and top: OpenSCAD's minus 1
                n = args["slices"]
                largs.append(("slices", T(num_text(max(n.value - 1, 0))) if isinstance(n, s.Num)
                              else CallD("max", [(None, T(f"{paren(e(n), ADD)} - 1", ADD)),
                                                 (None, T("0"))])))
            return self.apply("linear_extrude", largs, child, 3)
        if name == "rotate_extrude":
            args = self.bind(st, _MODULE_PARAMS[name], ctx)
            child = self.single(st.children, ctx, st.span, name)
            # cgdsl's rotate_extrude is OpenSCAD 2021's: full turns start at 180 degrees,
            # negative angles sweep clockwise
            rargs = [("angle", e(args["angle"]))] if "angle" in args else []
            part = self.apply("rotate_extrude", rargs, child, 3)
            return part
        if name == "offset":
            args = self.bind(st, _MODULE_PARAMS[name], ctx)
            child = self.single(st.children, ctx, st.span, name)
            oargs = [(k, e(args[k])) for k in ("r", "delta", "chamfer") if k in args]
            if "r" in args:
                oargs += self.fn_args(ctx)
            return self.apply("offset", oargs, child, 2)
        if name in ("for", "intersection_for"):
            return self.for_stmt(st, ctx)
        if name in ("let", "assign"):  # assign(): OpenSCAD's deprecated let statement
            bindings = [(self.var(a.name or "_"), e(a.value)) for a in st.args]
            inner_b, parts = self.group(st.children, ctx)
            doc = self.combine(bindings + inner_b, parts)
            return Part(doc, self.dim_of(parts)) if doc is not None else None
        if name in ("echo", "assert"):
            call = self.echo_call(st, ctx)
            parts = self.parts_of(st.children, ctx)
            doc = self.combine([(self.temp(name), call)] if call is not None else [], parts)
            return Part(doc, self.dim_of(parts)) if doc is not None else None
        if name in ("children", "child"):
            # child(i): OpenSCAD's deprecated spelling of children(i) (child() is child 0)
            if name == "child" and not st.args:
                st = s.Instance(st.span, "children", (s.Arg(None, s.Num(st.span, 0.0),
                                                             st.span),), st.children)
            return self.children_call(st, ctx)
        return self.primitive(st, ctx)

    def _hull_2d(self) -> bool:
        return "minkowski" in self.builtins  # the release that made hull 2D too

    def for_stmt(self, st: s.Instance, ctx: Ctx) -> Part | None:
        clauses = []
        loops = []
        for a in st.args:
            if a.name is None:
                raise self.refuse(f"`{st.name}` with an unnamed argument", a.span)
            loops.append(f"{self.var(a.name)} = {self.iterable(a.value, ctx).flat()}")
        clauses.append(f"for ({', '.join(loops)})")
        bindings, parts = self.group(st.children, ctx)
        if not parts:
            return None
        element: D
        if len(parts) == 1 and parts[0].guard is not None and not bindings:
            cond, inner = parts[0].guard
            clauses.append(f"if ({cond.flat()})")
            element = inner.doc
        else:
            element = self.combine(bindings, parts)  # type: ignore[assignment]
        head = "union" if st.name == "for" else "intersection"
        return Part(CallD(head, [(None, CompD(clauses, element))]), self.dim_of(parts))

    def children_call(self, st: s.Instance, ctx: Ctx) -> Part:
        owner = ctx.owner
        while owner is not None and owner.kind != "module":
            owner = owner.parent
        if owner is None:
            raise self.refuse("`children()` outside a module", st.span)
        if not st.args:
            return Part(CallD("union", [(None, T("children"))]), None)
        arg = st.args[0].value
        idx = self.expr(arg, ctx)
        if isinstance(arg, (s.Vector, s.RangeE)):
            k = self.temp("k")
            return Part(CallD("union", [(None, CompD([f"for ({k} = {idx.flat()})"],
                                                      T(f"children[{k}]")))]), None)
        return Part(T(f"children[{idx.flat()}]", POSTFIX), None)

    def user_call(self, d: DefInfo, st: s.Instance, ctx: Ctx) -> Part | None:
        if isinstance(d.node, s.ModuleDef) and not self._makes_geometry(d.node.body, set()):
            return None
        args = self.call_args(d, st.args, ctx)
        if d.children:
            bindings, parts = self.group(st.children, ctx)
            items: list[D] = []
            for p in parts:
                if p.guard is not None:
                    raise self.refuse(f"a child of `{d.name}` that may be empty (`if` "
                                      "without `else`)", st.span)
                items.append(p.doc)
            kids: D = ListD(items)
            if bindings:
                kids = LetD(bindings, kids)
            args.append(("children", kids))
        for a in st.args:
            if a.name in d.special_defaults:
                args.append((SPECIAL[a.name][0], self.expr(a.value, ctx)))
        if d.dim is None:
            d.dim = 3
            body = d.node.body if isinstance(d.node, s.ModuleDef) else ()
            d.dim = self._static_dim(body)
        return Part(CallD(d.cg, args), d.dim)

    def _makes_geometry(self, stmts: Iterable[s.Stmt], seen: set[str]) -> bool:
        """Whether statements can make geometry (not only echo, assert, `%`, `*`)."""
        for st in stmts:
            if isinstance(st, s.Instance):
                if "%" in st.modifiers or "*" in st.modifiers:
                    continue
                if st.name in ("echo", "assert", "let", "for", "color", "render", "union",
                               "translate", "rotate", "scale", "mirror", "multmatrix"):
                    if self._makes_geometry(st.children, seen):
                        return True
                    continue
                d = self.resolve("module", st.name, None)
                if d is not None and isinstance(d.node, s.ModuleDef):
                    if d.name in seen:
                        return True
                    if self._makes_geometry(d.node.body, seen | {d.name}):
                        return True
                    continue
                return True
            if isinstance(st, (s.IfStmt, s.Block)) and self._makes_geometry(sub_stmts(st),
                                                                            seen):
                return True
        return False

    def _special_defaults(self, d: DefInfo) -> set[str]:
        node = d.node
        return {p.name for p in node.params if p.name in SPECIAL and p.default is not None}

    def _static_dim(self, stmts: Iterable[s.Stmt]) -> int | None:
        for st in stmts:
            if isinstance(st, s.Instance):
                if st.name in ("circle", "square", "polygon", "text", "projection",
                               "offset"):
                    return 2
                if st.name in ("linear_extrude", "rotate_extrude", "cube", "sphere",
                               "cylinder", "polyhedron", "surface"):
                    return 3
                if st.name == "import":
                    for a in st.args:
                        if isinstance(a.value, s.Str):
                            return 2 if a.value.value.lower().endswith((".dxf", ".svg")) \
                                else 3
                d = self.resolve("module", st.name, None)
                if d is not None and d.dim is not None:
                    return d.dim
                inner = self._static_dim(st.children)
                if inner is not None:
                    return inner
            elif isinstance(st, (s.IfStmt, s.Block)):
                inner = self._static_dim(sub_stmts(st))
                if inner is not None:
                    return inner
        return None

    def call_args(self, d: DefInfo, args: tuple[s.Arg, ...], ctx: Ctx
                  ) -> list[tuple[str | None, D]]:
        params = [p.name for p in d.node.params]
        out: list[tuple[str | None, D]] = []
        positional = 0
        for a in args:
            if a.name is not None and a.name.startswith("$"):
                continue
            if a.name is None:
                if positional >= len(params):
                    continue  # OpenSCAD ignores surplus arguments
                positional += 1
                out.append((None, self.expr(a.value, ctx)))
            elif a.name in params:
                out.append((self.var(a.name), self.expr(a.value, ctx)))
        for x in d.extras:
            out.append((self.var(x), T(self.var(x))))
        return out

    def primitive(self, st: s.Instance, ctx: Ctx) -> Part:
        name = st.name
        e = lambda x: self.expr(x, ctx)  # noqa: E731
        if name not in _MODULE_PARAMS:
            raise self.refuse(f"the unknown module `{name}`", st.span,
                              "OpenSCAD ignores it with a warning; define it or remove it")
        args = self.bind(st, _MODULE_PARAMS[name], ctx)
        if name == "cube":
            cargs = [(None, e(args["size"]))] if "size" in args else []
            if "center" in args:
                cargs.append(("center", e(args["center"])))
            return Part(CallD("cube", cargs), 3)
        if name == "sphere" or (name == "circle" and "circle" not in self.builtins):
            r = self._radius(args, "r", "d", ctx)
            self.helpers.add(f"scad_{name}")
            return Part(CallD(f"scad_{name}", [(None, r)]), 3 if name == "sphere" else 2)
        if name == "circle":
            return Part(CallD("circle", [(None, self._radius(args, "r", "d", ctx))]), 2)
        if name == "cylinder":
            cargs = []
            for k in ("h", "r", "r1", "r2", "d", "d1", "d2", "center"):
                if k in args:
                    cargs.append((k, e(args[k])))
            return Part(CallD("cylinder", cargs + self.fn_args(ctx)), 3)
        if name == "square":
            if "square" not in self.builtins:
                self.helpers.add("scad_square")
            sargs = [(None, e(args["size"]))] if "size" in args else []
            if "center" in args:
                sargs.append(("center", e(args["center"])))
            return Part(CallD("square" if "square" in self.builtins else "scad_square",
                              sargs), 2)
        if name == "polygon":
            if "points" not in args:
                raise self.refuse("`polygon` without points", st.span)
            pts = e(args["points"])
            if "paths" in args and not (isinstance(args["paths"], s.Const)):
                p, i = self.temp("path"), self.temp("i")
                pts_name = pts.flat()
                if not isinstance(args["points"], s.Var):
                    pts_name = self.temp("points")
                    doc = LetD([(pts_name, pts)], CompD(
                        [f"for ({p} = {e(args['paths']).flat()})"],
                        CallD("polygon", [(None, CompD([f"for ({i} = {p})"],
                                                       T(f"{pts_name}[{i}]")))])))
                else:
                    doc = CompD([f"for ({p} = {e(args['paths']).flat()})"],
                                CallD("polygon", [(None, CompD([f"for ({i} = {p})"],
                                                               T(f"{pts_name}[{i}]")))]))
                return Part(doc, 2)
            return Part(CallD("polygon", [(None, pts)]), 2)
        if name == "polyhedron":
            faces = args.get("faces", args.get("triangles"))
            if "points" not in args or faces is None:
                raise self.refuse("`polyhedron` without points and faces", st.span)
            f = self.temp("f")
            # OpenSCAD lists faces clockwise seen from outside, cgdsl counter-clockwise
            return Part(CallD("polyhedron", [(None, e(args["points"])), (None, CompD(
                [f"for ({f} = {e(faces).flat()})"], CallD("reverse", [(None, T(f))])))]), 3)
        if name == "import":
            file = args.get("file")
            if not isinstance(file, s.Str):
                raise self.refuse("`import` of a file name that is not a string literal",
                                  st.span)
            ext = Path(file.value).suffix.lower()
            path = self.data_path(file.value)
            if "import" in self.builtins:
                iargs = [(None, T(string_text(path)))] + [
                    (k, e(v)) for k, v in args.items() if k in ("layer", "origin", "scale")]
                return Part(CallD("import", iargs), 3 if ext in _MESH_FORMATS else 2)
            if ext in _MESH_FORMATS:
                return Part(CallD("solid", [(None, CallD("import_mesh", [(None, T(
                    string_text(path)))]))]), 3)
            if "import" in self.builtins:
                return Part(CallD("import", [(None, T(string_text(path)))]), 2)
            raise self.refuse(f"`import` of a {ext or 'extensionless'} file", st.span,
                              "cgdsl reads STL/OFF/OBJ meshes (import_mesh); DXF/SVG "
                              "profiles are not available yet")
        if name in self.builtins and name in ("text", "surface", "projection", "resize"):
            first = _MODULE_PARAMS[name][0]
            targs = [(None if k == first and name in ("text", "surface") else k, e(v))
                     for k, v in args.items() if not (k == "font" and not self._bundled(v))]
            if name in ("projection", "resize"):
                child = self.single(st.children, ctx, st.span, name)
                return self.apply(name, targs, child, 2 if name == "projection" else None)
            return Part(CallD(name, targs + (self.fn_args(ctx) if name == "text" else [])),
                        2 if name == "text" else 3)
        raise self.refuse(f"`{name}`", st.span, f"cgdsl has no `{name}` yet")

    @staticmethod
    def _bundled(font: s.Expr) -> bool:
        """A font cgdsl bundles (others fall back to its default font, as OpenSCAD does
        for a font the system lacks)."""
        if not isinstance(font, s.Str):
            return True  # computed: cgdsl says at build time if it has no such font
        return font.value.lower().startswith(("dejavu", "liberation"))

    def data_path(self, path: str) -> str:
        if self.base_dir is None or self.out_dir is None:
            return path
        import os

        full = (self.base_dir / path).resolve()
        return os.path.relpath(full, self.out_dir.resolve()).replace(os.sep, "/")

    def _radius(self, args: dict[str, s.Expr], r: str, d: str, ctx: Ctx) -> D:
        if r in args:
            return self.expr(args[r], ctx)
        if d in args:
            return T(f"{paren(self.expr(args[d], ctx), MUL)} / 2", MUL)
        return T("1")

    def echo_call(self, st: s.Instance, ctx: Ctx) -> D | None:
        for a in st.args:
            for x in walk_exprs(a.value):
                if isinstance(x, s.Call) and isinstance(x.func, s.Var) and \
                        x.func.name in ("version", "version_num") and \
                        x.func.name not in self.builtins:
                    return None  # echo(version = version()): OpenSCAD's own version
        return CallD(st.name, self.args(st.args, ctx, labels=st.name == "echo"))

    def echo_stmt(self, st: s.Instance, ctx: Ctx) -> str | None:
        call = self.echo_call(st, ctx)
        if call is None:
            return f"// dropped: {st.name}(...) of OpenSCAD's version()"
        return render(call) + ";"

def _literal(x: s.Expr) -> bool:
    """A number, string, bool or list of them (what OpenSCAD's Customizer offers)."""
    if isinstance(x, (s.Num, s.Str)) or (isinstance(x, s.Const) and x.name != "undef"):
        return True
    if isinstance(x, s.Unary) and x.op == "-":
        return isinstance(x.operand, s.Num)
    if isinstance(x, s.Vector):
        return all(_literal(i) for i in x.items)
    return False


def _registry_names() -> set[str]:
    try:
        import cgdsl.eval.builtins
        from cgdsl.eval.registry import BUILTINS
    except ImportError:  # pragma: no cover
        return set()
    cgdsl.eval.builtins.load_all()  # the domains load on demand: the translator needs them all
    return set(BUILTINS)


def translate_source(text: str, file: str = "<input>", base_dir: Path | None = None,
                     out_dir: Path | None = None, stem: str = "model") -> Translation:
    """Translate OpenSCAD source text; ``base_dir`` locates ``use``/``include``/imports,
    ``out_dir`` is where the .cg goes (data file paths are made relative to it)."""
    emitter = Emitter(file, _registry_names(), base_dir, out_dir)
    return emitter.program(parse_scad(text, file), stem)


def translate_file(path: Path, out: Path | None = None) -> Translation:
    """Translate ``path``; ``out`` (default: beside it, ``.cg``) is the file to be written."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise TranslateError(f"no such file: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TranslateError(f"cannot read {path}: {exc}") from None
    out = out if out is not None else path.with_suffix(".cg")
    return translate_source(text, str(path), path.parent, out.parent, path.stem)
