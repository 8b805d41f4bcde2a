"""The import rules of the code base, read from the source with :mod:`ast` (nothing imported).

Used by tests/test_style.py on the real tree and by tests/test_import_rules.py on copies with
deliberate breaks. Every ``import`` counts, also inside functions (a lazy import that breaks
a cycle at run time is still a cycle in the design); only imports under ``if TYPE_CHECKING:``
are left out (they never run).
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class ImportEdge:
    """One import of a module of the package by another, with the names it takes."""

    source: str
    target: str
    names: tuple[str, ...]
    line: int


def package_modules(root: Path, package: str = "cgdsl") -> dict[str, Path]:
    """Dotted module name -> file, for every .py file of ``root/package``."""
    out: dict[str, Path] = {}
    for path in sorted((root / package).rglob("*.py")):
        parts = list(path.relative_to(root).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _type_checking_nodes(tree: ast.AST) -> set[int]:
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            skip.update(id(n) for n in ast.walk(node))
    return skip


def _absolute(module: str, is_package: bool, node: ast.ImportFrom) -> str | None:
    if not node.level:
        return node.module
    base = module.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def import_edges(root: Path, package: str = "cgdsl") -> Iterator[ImportEdge]:
    """Every import of a package module by a package module.

    ``from a.b import c`` is an edge to ``a.b.c`` when that is a module, else to ``a.b``
    (importing a submodule is not counted as importing its package's ``__init__``).
    """
    modules = package_modules(root, package)
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        skip = _type_checking_nodes(tree)
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            if isinstance(node, ast.Import):
                for alias in node.names:
                    if alias.name in modules:
                        yield ImportEdge(name, alias.name, (), node.lineno)
            elif isinstance(node, ast.ImportFrom):
                target = _absolute(name, path.name == "__init__.py", node)
                if target is None or target.split(".")[0] != package:
                    continue
                plain = []
                for alias in node.names:
                    sub = f"{target}.{alias.name}"
                    if sub in modules:
                        yield ImportEdge(name, sub, (), node.lineno)
                    else:
                        plain.append(alias.name)
                if plain and target in modules:
                    yield ImportEdge(name, target, tuple(plain), node.lineno)


def import_cycles(root: Path, package: str = "cgdsl") -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan), sorted."""
    graph: dict[str, set[str]] = {m: set() for m in package_modules(root, package)}
    for edge in import_edges(root, package):
        if edge.target != edge.source:
            graph[edge.source].add(edge.target)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        # Iterative DFS (no recursion limit on deep graphs): frames of (vertex, successors).
        work = [(v, iter(sorted(graph[v])))]
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        while work:
            node, succ = work[-1]
            for w in succ:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[node] = min(low[node], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        comp.append(w)
                        if w == node:
                            break
                    if len(comp) > 1:
                        found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return sorted(found)


def private_imports(root: Path, package: str = "cgdsl") -> list[str]:
    """``module:line imports _name from other`` for every private name taken across modules."""
    out = []
    for edge in import_edges(root, package):
        for n in edge.names:
            if n.startswith("_") and not n.startswith("__") and edge.target != edge.source:
                out.append(f"{edge.source}:{edge.line} imports {n} from {edge.target}")
    return sorted(out)


def forbidden_imports(root: Path, layer: str, forbidden: tuple[str, ...]) -> list[str]:
    """Imports by modules of ``layer`` (a dotted prefix) of any module under ``forbidden``
    prefixes, third-party or of the package."""
    out = []
    for name, path in package_modules(root).items():
        if name != layer and not name.startswith(layer + "."):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        skip = _type_checking_nodes(tree)
        for node in ast.walk(tree):
            if id(node) in skip:
                continue
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                t = _absolute(name, path.name == "__init__.py", node)
                targets = [t] if t else []
            for t in targets:
                if any(t == f or t.startswith(f + ".") for f in forbidden):
                    out.append(f"{name}:{node.lineno} imports {t}")
    return sorted(out)


def private_imports_by(
    root: Path, folders: tuple[str, ...] = ("tests", "bench", "fuzz"), package: str = "cgdsl"
) -> list[str]:
    """``file:line imports _name from module`` for every private name of ``package`` that
    a file under ``folders`` (the tests, benchmarks, fuzzers) imports: they use what the
    package makes public, as its own modules do."""
    out = []
    for folder in folders:
        for path in sorted((root / folder).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
            for node in ast.walk(tree):
                if not (isinstance(node, ast.ImportFrom) and node.module and not node.level):
                    continue
                if node.module.split(".")[0] != package:
                    continue
                for alias in node.names:
                    if alias.name.startswith("_") and not alias.name.startswith("__"):
                        rel = path.relative_to(root).as_posix()
                        out.append(f"{rel}:{node.lineno} imports {alias.name} from {node.module}")
    return sorted(out)
