"""What the translator knows of a program before emitting it: definitions and scopes.

The pieces of geometry being emitted (:class:`Part`), every module/function definition with
its bound and referenced names (:class:`DefInfo`; modules defined inside modules are lifted
with the enclosing names they use), the walkers over the OpenSCAD AST, name mangling for
cgdsl's reserved words and builtins, and ``use``/``include`` splicing. A mixin of
:class:`cgdsl.scad.emit.Emitter`. Must not import lark, cgdsl.grammar, cgdsl.kernel or
cgdsl.geometry.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from cgdsl.errors import Span
from cgdsl.scad import syntax as s
from cgdsl.scad.doc import D
from cgdsl.scad.parser import parse_scad
from cgdsl.scad.prelude import HELPERS
from cgdsl.scad.syntax import TranslateError

__all__ = ["Part", "DefInfo", "Ctx", "Analysis", "library_folders", "walk_exprs",
           "stmt_exprs", "sub_stmts", "CG_RESERVED", "GENERATED", "SPECIAL", "VIEWPORT"]

#: cgdsl words an OpenSCAD name may not use as it is
CG_RESERVED = {"param", "import", "as", "for", "if", "let", "function", "true", "false",
                "undef", "else", "each"}
#: names the translation itself uses
GENERATED = {"children", "model", "fn_arg", "fa_arg", "fs_arg"}
#: special variables a module may declare as parameters, and the .cg parameter used
SPECIAL = {"$fn": ("fn_arg", "0"), "$fa": ("fa_arg", "12"), "$fs": ("fs_arg", "2")}
VIEWPORT = {"$vpr", "$vpt", "$vpd", "$vpf"}


@dataclass
class Part:
    """One piece of geometry: its expression, its dimension (2, 3 or None: unknown) and,
    for a part that may be empty (``if`` without ``else``), the guard and guarded part."""

    doc: D
    dim: int | None = 3
    guard: tuple[D, Part] | None = None


@dataclass
class DefInfo:
    kind: str  # "module" | "function"
    name: str
    node: s.ModuleDef | s.FunctionDef
    parent: DefInfo | None
    cg: str = ""
    bound: set[str] = field(default_factory=set)
    refs: set[str] = field(default_factory=set)
    calls: set[tuple[str, str]] = field(default_factory=set)
    local: dict[tuple[str, str], DefInfo] = field(default_factory=dict)
    extras: list[str] = field(default_factory=list)
    special_defaults: dict[str, s.Expr] = field(default_factory=dict)
    children: bool = False
    dim: int | None = None


@dataclass
class Ctx:
    """Where an expression or statement is translated."""

    owner: DefInfo | None  # the module/function whose body this is (None: the file)
    special: dict[str, D]  # "$fn" -> its current value
    top: bool = False



def library_folders() -> list[Path]:
    """OpenSCAD's library search path after the file's own folder: OPENSCADPATH, the user's
    and the system's library folders (as OpenSCAD 2021 on Linux)."""
    import os

    folders = [Path(p) for p in os.environ.get("OPENSCADPATH", "").split(os.pathsep) if p]
    folders.append(Path.home() / ".local" / "share" / "OpenSCAD" / "libraries")
    folders.append(Path("/usr/share/openscad/libraries"))
    return folders


def walk_exprs(e: s.Expr | None) -> Iterator[s.Expr]:
    if e is None:
        return
    yield e
    for name in getattr(e, "__dataclass_fields__", {}):
        v = getattr(e, name)
        if isinstance(v, s.Expr):
            yield from walk_exprs(v)
        elif isinstance(v, tuple):
            for item in v:
                if isinstance(item, s.Expr):
                    yield from walk_exprs(item)
                elif isinstance(item, (s.Arg, s.Param)):
                    yield from walk_exprs(item.value if isinstance(item, s.Arg)
                                           else item.default)


def stmt_exprs(st: s.Stmt) -> Iterator[s.Expr]:
    if isinstance(st, s.Assign):
        yield from walk_exprs(st.value)
    elif isinstance(st, s.Instance):
        for a in st.args:
            yield from walk_exprs(a.value)
    elif isinstance(st, s.IfStmt):
        yield from walk_exprs(st.cond)
    elif isinstance(st, s.FunctionDef):
        yield from walk_exprs(st.body)
        for p in st.params:
            yield from walk_exprs(p.default)
    elif isinstance(st, s.ModuleDef):
        for p in st.params:
            yield from walk_exprs(p.default)


def sub_stmts(st: s.Stmt) -> tuple[s.Stmt, ...]:
    if isinstance(st, s.Instance):
        return st.children
    if isinstance(st, s.IfStmt):
        return st.then + (st.other or ())
    if isinstance(st, s.Block):
        return st.body
    return ()


class Analysis:
    """Names, scopes and the definitions' plan (mixed into the emitter)."""

    file: str
    builtins: set[str]
    defs: list[DefInfo]
    file_defs: dict[tuple[str, str], DefInfo]
    counter: int
    uses_special: set[str]
    uses_t: bool
    all_vars: set[str]
    bool_vars: set[str]

    def __init__(self, *args: Any, **kwargs: Any) -> None:  # pragma: no cover
        raise TypeError("a mixin")

    def var(self, name: str) -> str:
        if name in CG_RESERVED or name in GENERATED or name in self.builtins \
                or name in HELPERS or not (name[0].isalpha() or name[0] == "_"):
            base = name if (name[0].isalpha() or name[0] == "_") else "n" + name
            return base + "_"
        return name

    def temp(self, stem: str) -> str:
        self.counter += 1
        return f"_{stem}{self.counter}"

    def refuse(self, what: str, span: Span, hint: str | None = None) -> TranslateError:
        return TranslateError(f"cannot translate {what}", span, hint)

    # ------------------------------------------------------------------ pre-pass
    def expand_uses(self, stmts: tuple[s.Stmt, ...], base: Path | None, depth: int = 0
                    ) -> tuple[s.Stmt, ...]:
        out: list[s.Stmt] = []
        for st in stmts:
            if not isinstance(st, s.UseStmt):
                out.append(st)
                continue
            if base is None:
                raise self.refuse(f"`{st.kind} <{st.path}>` without a file location", st.span)
            path = next((p for p in (d / st.path for d in [base, *library_folders()])
                         if p.is_file()), None)
            if path is None or depth > 20:
                where = ", ".join(str(d) for d in [base, *library_folders()])
                raise self.refuse(f"`{st.kind} <{st.path}>`", st.span,
                                  f"the library is not found (looked in {where})")
            text = path.read_text(encoding="utf-8-sig", errors="replace")
            lib = self.expand_uses(parse_scad(text, str(path)), path.parent, depth + 1)
            if st.kind == "include":
                out.extend(lib)
            else:
                out.extend(x for x in lib if isinstance(x, (s.ModuleDef, s.FunctionDef,
                                                             s.Assign)))
        return tuple(out)

    def collect(self, stmts: Iterable[s.Stmt], owner: DefInfo | None) -> None:
        table = owner.local if owner is not None else self.file_defs
        for st in stmts:
            if isinstance(st, (s.ModuleDef, s.FunctionDef)):
                kind = "module" if isinstance(st, s.ModuleDef) else "function"
                info = DefInfo(kind, st.name, st, owner)
                table[(kind, st.name)] = info
                self.defs.append(info)
                info.bound |= {p.name for p in st.params}
                for p in st.params:
                    if p.name.startswith("$"):
                        self.note_special(p.name)
                self.bool_vars |= {p.name for p in st.params if isinstance(p.default, s.Const)
                                   and p.default.name in ("true", "false")}
                if isinstance(st, s.ModuleDef):
                    self.collect(st.body, info)
                else:
                    self.scan_expr(st.body, info)
                for p in st.params:
                    self.scan_expr(p.default, info)
                continue
            self.scan_stmt(st, owner)

    def scan_stmt(self, st: s.Stmt, owner: DefInfo | None) -> None:
        if isinstance(st, s.Assign):
            if st.name.startswith("$"):
                self.note_special(st.name)
            else:
                self.all_vars.add(st.name)
                if isinstance(st.value, s.Const) and st.value.name in ("true", "false"):
                    self.bool_vars.add(st.name)
                if owner is not None:
                    owner.bound.add(st.name)
        if isinstance(st, s.Instance):
            if st.name in ("for", "let", "assign", "intersection_for") and owner is not None:
                owner.bound |= {a.name for a in st.args if a.name}
            for a in st.args:
                if a.name and a.name.startswith("$"):
                    self.note_special(a.name)
            if owner is not None:
                owner.calls.add(("module", st.name))
                if st.name in ("children", "child"):
                    owner.children = True
        for e in stmt_exprs(st):
            self.scan_expr(e, owner)
        self.collect(sub_stmts(st), owner)

    def note_special(self, name: str) -> None:
        if name in SPECIAL:
            self.uses_special.add(name)
        elif name == "$t":
            self.uses_t = True

    def scan_expr(self, e: s.Expr | None, owner: DefInfo | None) -> None:
        for x in walk_exprs(e):
            if isinstance(x, s.Var):
                if x.name.startswith("$"):
                    self.note_special(x.name)
                    if x.name == "$children" and owner is not None:
                        owner.children = True
                elif owner is not None:
                    owner.refs.add(x.name)
            elif isinstance(x, s.Call) and isinstance(x.func, s.Var) and owner is not None:
                owner.calls.add(("function", x.func.name))
            elif isinstance(x, (s.LetE, s.CompLet, s.CompFor)) and owner is not None:
                owner.bound |= {a.name for a in x.bindings if a.name}
            elif isinstance(x, s.FuncLit) and owner is not None:
                owner.bound |= {p.name for p in x.params}

    def resolve(self, kind: str, name: str, owner: DefInfo | None) -> DefInfo | None:
        d = owner
        while d is not None:
            if (kind, name) in d.local:
                return d.local[(kind, name)]
            if d.kind == kind and d.name == name and d.parent is None:
                pass
            d = d.parent
        return self.file_defs.get((kind, name))

    def plan(self) -> None:
        """Names of every definition, lifted definitions' extra parameters."""
        taken = set(self.all_vars) | set(HELPERS)
        for d in self.defs:
            base = self.var(d.name)
            cg = base
            if d.kind == "module" and (cg in taken or (("function", d.name) in
                                                       self.file_defs)):
                cg = base + "_module"
            n = 2
            while cg in taken:
                cg = f"{base}_{n}"
                n += 1
            d.cg = cg
            taken.add(cg)
        for d in self.defs:
            if d.parent is not None:
                chain = self._bound_chain(d.parent)
                d.extras = sorted((d.refs - d.bound) & chain)
        changed = True
        while changed:
            changed = False
            for d in self.defs:
                for kind, name in d.calls:
                    callee = self.resolve(kind, name, d)
                    if callee is None or callee is d or not callee.extras:
                        continue
                    if callee.children and d.kind == "module":
                        pass
                    need = [x for x in callee.extras if x not in d.bound
                            and x not in d.extras]
                    if need and d.parent is not None:
                        d.extras = sorted(set(d.extras) | set(need))
                        changed = True

    def _bound_chain(self, d: DefInfo | None) -> set[str]:
        out: set[str] = set()
        while d is not None:
            out |= d.bound
            d = d.parent
        return out

