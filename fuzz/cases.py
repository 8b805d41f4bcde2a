"""Case generators of the fuzzing harness: scripts, mutated models, malformed meshes.

Every generator takes ``(seed, index)`` and is deterministic (``random.Random`` seeded
with a string: the same case in every process and under every PYTHONHASHSEED).
"""

from __future__ import annotations

import random
import re
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tests import robustness_cases as rc

ROOT = Path(__file__).resolve().parent.parent
MODELS = ROOT / "models"

__all__ = ["Case", "script_case", "mutation_case", "mesh_case", "KINDS", "make_case"]


@dataclass(frozen=True)
class Case:
    """One input: ``text`` (a script, or a mesh file's bytes as latin-1) and where it is
    evaluated (``name``: the script's or mesh's file name; ``model``: the model it was
    mutated from, whose folder it runs in)."""

    kind: str
    index: int
    name: str
    text: str
    model: str | None = None


# ---------------------------------------------------------------------------------------
# Generated scripts

HOSTILE_NUMBERS = ["0", "-0", "1", "-1", "0.5", "3", "7", "1e-308", "5e-324", "1e308", "-1e308",
                   "INF", "-INF", "2147483648", "1e15", "99999999999999999999", "1e-45",
                   "0.3333333333333333", "2.5", "-2.5", "1e9"]
LAMBDAS = ["x -> x", "x -> x * 2", "x -> undef", "(a, b) -> a", "(k, i) -> 0.3",
           "(k, i) -> -1", "(k, i) -> 1e308", "p -> [p[0], p[1]]", "p -> 1e308 * p",
           "(a, b) -> true", "p -> true", "x -> error(\"boom\")", "() -> 1", "(i, p) -> 2"]
OPERATORS = ["+", "-", "*", "/", "%", "^", "==", "!=", "<", "&", "&&", "||"]


def _builtins() -> dict[str, Any]:
    import cgdsl.eval.builtins  # noqa: F401  (registers the builtins)
    from cgdsl.eval.registry import BUILTINS

    return BUILTINS


class _Gen:
    def __init__(self, rng: random.Random, names: list[str]):
        self.rng = rng
        self.names = names  # names defined so far (prelude values and earlier results)
        self.builtins = _builtins()

    def number(self) -> str:
        return self.rng.choice(HOSTILE_NUMBERS)

    def list_value(self, depth: int) -> str:
        r = self.rng.random()
        if r < 0.3:
            n = self.rng.choice([0, 1, 2, 3, 4, 9, 100, 5000])
            k = self.number()
            return self.rng.choice([f"[for (i = [0 : {n}]) [i, i * {k}]]",
                                    f"[for (i = [0 : {n}]) [i, {k}, i]]",
                                    f"[for (i = [0 : {n}]) i * {k}]",
                                    f"[for (i = [0 : 3]) [for (j = [0 : 3]) [i, j, {k}]]]"])
        if r < 0.45:
            return f"[{self.number()} : {self.number()} : {self.number()}]"
        n = self.rng.choice([0, 1, 2, 3, 4])
        return "[" + ", ".join(self.value(depth + 1) for _ in range(n)) + "]"

    def value(self, depth: int = 0) -> str:
        r = self.rng.random()
        if depth > 2 or r < 0.25:
            return self.rng.choice(rc.BAD_VALUES)
        if r < 0.40:
            return self.number()
        if r < 0.55:
            return self.rng.choice(self.names)
        if r < 0.68:
            return self.list_value(depth)
        if r < 0.76:
            return self.rng.choice(LAMBDAS)
        if r < 0.86:
            return self.call(depth + 1)
        if r < 0.93:
            return f"{self.value(depth + 1)} {self.rng.choice(OPERATORS)} {self.value(depth + 1)}"
        if r < 0.96:
            return f"({self.value(depth + 1)} ? {self.value(depth + 1)} : {self.value(depth + 1)})"
        return f"let (t = {self.value(depth + 1)}) t"

    def call(self, depth: int, name: str | None = None) -> str:
        name = name or self.rng.choice(sorted(self.builtins))
        fn = self.builtins[name]
        base = rc.BASE_ARGS.get(name)
        if base is None:
            base = rc.derived_args(fn)
        if isinstance(base, list):  # *args builtins
            n = self.rng.choice([0, 1, 2, 3])
            args = [self.rng.choice(base) if base and self.rng.random() < 0.5
                    else self.value(depth) for _ in range(n)]
            return f"{name}({', '.join(args)})"
        params = [p.name for p in fn.positional + fn.keyword_only]
        parts: list[str] = []
        positional = self.rng.random() < 0.3
        for i, p in enumerate(params):
            if p not in base and self.rng.random() < 0.6:
                continue
            given = base.get(p) if p in base and self.rng.random() < 0.5 else self.value(depth)
            if given is None:
                continue
            parts.append(given if positional and i == len(parts) else f"{p} = {given}")
        if self.rng.random() < 0.05:
            parts.append(f"{self.rng.choice(['bogus', 'level', 'tolerance'])} = 1")
        if self.rng.random() < 0.05:
            parts.insert(0, self.value(depth))
        return f"{name}({', '.join(parts)})"

    def member(self, prelude: dict[str, Any]) -> str | None:
        from cgdsl.eval.registry import member_names

        name = self.rng.choice(sorted(prelude))
        members = member_names(prelude[name])
        if not members:
            return None
        m = self.rng.choice(members)
        if self.rng.random() < 0.5:
            return f"{name}.{m}"
        args = ", ".join(self.value(1) for _ in range(self.rng.choice([0, 1, 2])))
        return f"{name}.{m}({args})"


def script_case(seed: int, index: int, prelude: dict[str, Any] | None = None) -> Case:
    """A generated script; case ``index`` calls builtin number ``index`` (mod their
    count) first, so every builtin is called in every run of more cases than builtins."""
    rng = random.Random(f"script:{seed}:{index}")
    gen = _Gen(rng, list(rc.PRELUDE_NAMES))
    names = sorted(gen.builtins)
    lines: list[str] = []
    for k in range(rng.choice([1, 1, 2, 3])):
        if k == 0:
            expr = gen.call(0, names[index % len(names)])
        elif prelude is not None and rng.random() < 0.3:
            expr = gen.member(prelude) or gen.call(0)
        else:
            expr = gen.call(0) if rng.random() < 0.7 else gen.value(0)
        lines.append(f"v{k} = {expr};")
        gen.names.append(f"v{k}")
    if prelude is not None and rng.random() < 0.3:
        expr = gen.member(prelude)
        if expr:
            lines.append(f"m = {expr};")
    return Case("script", index, "case.cg", "\n".join(lines) + "\n")


# ---------------------------------------------------------------------------------------
# Mutations of models/*.cg

_TOKEN = re.compile(r'"(?:[^"\\\n]|\\.)*"|[A-Za-z_]\w*|\d+\.?\d*(?:[eE][-+]?\d+)?|\s+|.',
                    re.DOTALL)
_INSERTS = ["(", ")", "[", "]", ";", ",", "=", "-", "*", "/", "^", "?", ":", ".", "->",
            "undef", "INF", "1e308", "0", "-1", '"x"', "for", "let", "[0 : 1e9]", "//", "/*",
            "\x00", "\xff", "\u00e9", "a9", "2147483648"]


def _models() -> list[Path]:
    return sorted(MODELS.glob("*.cg"))


def mutation_case(seed: int, index: int) -> Case:
    """A model with 1-3 token or byte mutations (models taken in turn)."""
    rng = random.Random(f"mutation:{seed}:{index}")
    models = _models()
    model = models[index % len(models)]
    text = model.read_text(encoding="utf-8")
    for _ in range(rng.choice([1, 1, 2, 3])):
        tokens = _TOKEN.findall(text)
        solid = [i for i, t in enumerate(tokens) if not t.isspace()]
        if not solid:
            break
        r = rng.random()
        i = rng.choice(solid)
        if r < 0.25 and re.fullmatch(r"\d+\.?\d*(?:[eE][-+]?\d+)?", tokens[i] or "x"):
            tokens[i] = rng.choice(HOSTILE_NUMBERS)
        elif r < 0.25:
            numbers = [j for j in solid if tokens[j][:1].isdigit()]
            if numbers:
                tokens[rng.choice(numbers)] = rng.choice(HOSTILE_NUMBERS)
        elif r < 0.4:
            tokens[i] = ""
        elif r < 0.5:
            tokens[i] = tokens[i] * 2
        elif r < 0.6:
            j = rng.choice(solid)
            tokens[i], tokens[j] = tokens[j], tokens[i]
        elif r < 0.72:
            names = [tokens[j] for j in solid if tokens[j][:1].isalpha()] + sorted(_builtins())
            if tokens[i][:1].isalpha():
                tokens[i] = rng.choice(names)
            else:
                tokens.insert(i, rng.choice(names) + " ")
        elif r < 0.85:
            tokens.insert(i, rng.choice(_INSERTS))
        elif r < 0.93:
            raw = bytearray("".join(tokens).encode("utf-8"))
            if raw:
                raw[rng.randrange(len(raw))] = rng.randrange(256)
            tokens = [raw.decode("utf-8", "replace")]
        else:
            joined = "".join(tokens)
            tokens = [joined[: rng.randrange(len(joined) + 1)]]
        text = "".join(tokens)
    return Case("mutation", index, model.name, text, model=model.name)


# ---------------------------------------------------------------------------------------
# Malformed meshes

_CUBE_V = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1],
           [0, 1, 1]]
_CUBE_F = [[1, 4, 3, 2], [5, 6, 7, 8], [1, 2, 6, 5], [2, 3, 7, 6], [3, 4, 8, 7], [4, 1, 5, 8]]
_MESH_TOKENS = ["nan", "inf", "-inf", "-1", "0", "1e308", "-1e308", "99999999999999999999",
                "-99999999999999999999", "x", "", "1/2/3", "0.5", "2147483648", "1e-320", "#"]


def _obj_text(rng: random.Random) -> str:
    lines = [f"v {x} {y} {z}" + (" 1" if rng.random() < 0.1 else "") for x, y, z in _CUBE_V]
    lines += ["f " + " ".join(map(str, f)) for f in _CUBE_F]
    if rng.random() < 0.3:
        lines.append(rng.choice(["t crease 2/1/0 0 1 3", "t corner 1/1/0 0 10",
                                 "t crease 3/1/0 0 1 2 5", "t interpolateboundary 1/0/0 1"]))
    return "\n".join(lines) + "\n"


def _off_text() -> str:
    lines = ["OFF", f"{len(_CUBE_V)} {len(_CUBE_F)} 0"]
    lines += [" ".join(map(str, v)) for v in _CUBE_V]
    lines += ["4 " + " ".join(str(i - 1) for i in f) for f in _CUBE_F]
    return "\n".join(lines) + "\n"


def _tris() -> list[list[list[int]]]:
    out = []
    for f in _CUBE_F:
        a, b, c, d = (_CUBE_V[i - 1] for i in f)
        out += [[a, b, c], [a, c, d]]
    return out


def _stl_ascii() -> str:
    lines = ["solid cube"]
    for tri in _tris():
        lines += ["facet normal 0 0 0", " outer loop"]
        lines += [f"  vertex {x} {y} {z}" for x, y, z in tri]
        lines += [" endloop", "endfacet"]
    return "\n".join(lines + ["endsolid cube"]) + "\n"


def _stl_binary(rng: random.Random) -> bytes:
    tris = _tris()
    count = len(tris) if rng.random() < 0.7 else rng.choice([0, 1, 2**31, 2**32 - 1, 13])
    out = bytearray(b"binary".ljust(80, b" ") + struct.pack("<I", count))
    for tri in tris:
        values = [0.0, 0.0, 0.0] + [float(c) for p in tri for c in p]
        if rng.random() < 0.1:
            values[rng.randrange(len(values))] = rng.choice([float("nan"), float("inf"), 1e38])
        out += struct.pack("<12f", *values) + b"\0\0"
    return bytes(out)


def mesh_case(seed: int, index: int) -> Case:
    """A cube mesh in OBJ/OFF/STL with 1-4 corruptions (token swaps, dropped or repeated
    lines, truncation, random bytes, absurd counts and indices)."""
    rng = random.Random(f"mesh:{seed}:{index}")
    fmt = ("obj", "off", "stl", "stlb")[index % 4]
    if fmt == "stlb":
        data = bytearray(_stl_binary(rng))
        for _ in range(rng.choice([0, 1, 2])):
            if rng.random() < 0.5 and data:
                data[rng.randrange(len(data))] = rng.randrange(256)
            else:
                data = data[: rng.randrange(len(data) + 1)]
        return Case("mesh", index, "case.stl", bytes(data).decode("latin-1"))
    text = {"obj": _obj_text(rng), "off": _off_text(), "stl": _stl_ascii()}[fmt]
    for _ in range(rng.choice([1, 1, 2, 3, 4])):
        lines = text.split("\n")
        r = rng.random()
        k = rng.randrange(len(lines))
        if r < 0.45:
            toks = lines[k].split(" ")
            toks[rng.randrange(len(toks))] = rng.choice(_MESH_TOKENS)
            lines[k] = " ".join(toks)
        elif r < 0.6:
            del lines[k]
        elif r < 0.7:
            lines.insert(k, lines[k])
        elif r < 0.8:
            lines = lines[:k]
        elif r < 0.9:
            lines[k] = "".join(chr(rng.randrange(256)) for _ in range(rng.randrange(1, 12)))
        else:
            lines.insert(k, rng.choice(["f 1 1 1", "f 1 2", "f 1 2 3 4 5 6 7 8 9", "v 1 2",
                                        "OFF", "999999999999 1 0", "facet normal", "vertex",
                                        "f -1 -2 -3", "v 0 0 0 -1", "v 0 0 0 0"]))
        text = "\n".join(lines)
    suffix = {"obj": ".obj", "off": ".off", "stl": ".stl"}[fmt]
    return Case("mesh", index, f"case{suffix}", text)


KINDS = ("script", "mutation", "mesh")


def make_case(kind: str, seed: int, index: int, prelude: dict[str, Any] | None = None) -> Case:
    if kind == "script":
        return script_case(seed, index, prelude)
    if kind == "mutation":
        return mutation_case(seed, index)
    if kind == "mesh":
        return mesh_case(seed, index)
    raise ValueError(f"unknown kind {kind!r}")
