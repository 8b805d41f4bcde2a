"""The variants of a sweep: grids, tables, names (cgdsl.batch.variants).

A variant is a name and a mapping ``parameter -> text``; the text is exactly what
``cgdsl build -D name=text`` would get, so a variant builds the same bytes as that
command. Grids are products of ranges (``width=40:80:10``, start:stop:step with the stop
included) and lists (``holes=[true,false]``); tables are CSV (a header of parameter
names, an optional ``name`` column, an empty cell keeps the default), JSON (a list of
objects) or OpenSCAD Customizer parameter sets
(``{"parameterSets": {"name": {"p": "value"}}, "fileFormatVersion": "1"}``).

Pure Python: imports nothing from the rest of cgdsl except :mod:`cgdsl.errors`.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

__all__ = [
    "Variant",
    "VariantSpecError",
    "parse_grid",
    "grid_values",
    "read_table",
    "value_text",
    "make_variants",
    "RESERVED_NAMES",
]

#: Names a variant folder may not take (the summary files beside the folders).
RESERVED_NAMES = frozenset({"sweep.json", "sweep.csv"})

_MAX_VARIANTS = 100_000
_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


class VariantSpecError(ValueError):
    """A grid or table that cannot be read (a usage error: exit code 2)."""


@dataclass(frozen=True)
class Variant:
    """One parameter set: its folder name and its ``-D`` texts, in order."""

    name: str
    params: dict[str, str] = field(default_factory=dict)


def value_text(value: Any) -> str:
    """The ``-D`` text of a Python/JSON value: ``true``, ``40``, ``0.5``, ``[1, 2]``.

    Strings are returned as they are (like ``-D label=text`` for a string parameter,
    or a .cg expression for any other parameter).
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value != value or value in (float("inf"), float("-inf")):
            raise VariantSpecError(f"{value!r} is not a number a script can take")
        return str(int(value)) if value.is_integer() and abs(value) < 1e16 else repr(value)
    if isinstance(value, str):
        return value
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_element_text(v) for v in value) + "]"
    if value is None:
        raise VariantSpecError("null/None is not a parameter value (leave the cell out)")
    raise VariantSpecError(f"cannot pass a {type(value).__name__} as a parameter")


def _element_text(value: Any) -> str:
    if isinstance(value, str):
        return json.dumps(value)  # inside a list a string needs quotes
    return value_text(value)


def _split_top(text: str) -> list[str]:
    """Split ``a, [b, c], "d,e"`` at the commas outside brackets and quotes."""
    parts: list[str] = []
    depth = 0
    quote = False
    start = 0
    i = 0
    while i < len(text):
        ch = text[i]
        if quote:
            if ch == "\\":
                i += 1
            elif ch == '"':
                quote = False
        elif ch == '"':
            quote = True
        elif ch in "[(":
            depth += 1
        elif ch in "])":
            depth -= 1
        elif ch == "," and depth == 0:
            parts.append(text[start:i].strip())
            start = i + 1
        i += 1
    parts.append(text[start:].strip())
    return parts


def _decimal(text: str, spec: str) -> Decimal:
    try:
        d = Decimal(text.strip())
    except InvalidOperation:
        raise VariantSpecError(f"--grid {spec}: {text.strip()!r} is not a number") from None
    if not d.is_finite():
        raise VariantSpecError(f"--grid {spec}: {text.strip()!r} is not a finite number")
    return d


def _decimal_text(d: Decimal) -> str:
    text = format(d.normalize(), "f")
    return "0" if text in ("-0", "") else text


def grid_values(spec: str, name: str, text: str) -> list[str]:
    """The ``-D`` texts of one grid axis: ``a:b[:step]``, ``[x, y, ...]`` or one value."""
    text = text.strip()
    if not text:
        raise VariantSpecError(f"--grid {spec}: no values after `=`")
    if text.startswith("[") and text.endswith("]"):
        items = _split_top(text[1:-1])
        if items == [""]:
            raise VariantSpecError(f"--grid {spec}: the list is empty")
        if any(not item for item in items):
            raise VariantSpecError(f"--grid {spec}: an empty item in the list")
        return items
    if ":" in text and not text.startswith(("[", '"')):
        bits = text.split(":")
        if len(bits) not in (2, 3):
            raise VariantSpecError(f"--grid {spec}: a range is start:stop or start:stop:step")
        start, stop = _decimal(bits[0], spec), _decimal(bits[1], spec)
        step = _decimal(bits[2], spec) if len(bits) == 3 else Decimal(1)
        if step == 0:
            raise VariantSpecError(f"--grid {spec}: the step must not be 0")
        if (stop - start) * step < 0:
            raise VariantSpecError(f"--grid {spec}: the step goes away from the stop")
        count = int((stop - start) / step) + 1  # exact in Decimal: the stop is included
        if count > _MAX_VARIANTS:
            raise VariantSpecError(f"--grid {spec}: {count} values is too many")
        return [_decimal_text(start + i * step) for i in range(count)]
    return [text]


def parse_grid(specs: Iterable[str] | Mapping[str, Any]) -> list[tuple[str, list[str]]]:
    """Axes from ``--grid NAME=SPEC`` texts, or from a mapping name -> values/spec text."""
    axes: list[tuple[str, list[str]]] = []
    if isinstance(specs, Mapping):
        for name, values in specs.items():
            _check_name(str(name), f"grid {name!r}")
            if isinstance(values, str):
                axes.append((str(name), grid_values(f"{name}={values}", str(name), values)))
            elif isinstance(values, (list, tuple, range)):
                if not values:
                    raise VariantSpecError(f"grid {name}: no values")
                axes.append((str(name), [value_text(v) for v in values]))
            else:
                axes.append((str(name), [value_text(values)]))
    else:
        for spec in specs:
            name, sep, text = spec.partition("=")
            name = name.strip()
            if not sep:
                raise VariantSpecError(f"--grid {spec}: expected NAME=VALUES")
            _check_name(name, f"--grid {spec}")
            axes.append((name, grid_values(spec, name, text)))
    seen: set[str] = set()
    for name, _ in axes:
        if name in seen:
            raise VariantSpecError(f"--grid: `{name}` is given twice")
        seen.add(name)
    return axes


def _check_name(name: str, where: str) -> None:
    if not _NAME_RE.match(name):
        raise VariantSpecError(f"{where}: `{name}` is not a valid parameter name")


# ----------------------------------------------------------------------------- tables


def read_table(source: str | Path | Sequence[Mapping[str, Any]] | Mapping[str, Any]
               ) -> list[tuple[str | None, dict[str, str]]]:
    """Rows ``(name or None, params)`` from a CSV/JSON file, or from data already loaded."""
    if isinstance(source, (str, Path)):
        path = Path(source)
        try:
            text = path.read_text(encoding="utf-8-sig")
        except OSError as exc:
            raise VariantSpecError(f"--table {path}: cannot read it "
                                   f"({exc.strerror or exc})") from None
        except UnicodeDecodeError:
            raise VariantSpecError(f"--table {path}: not UTF-8 text") from None
        if path.suffix.lower() == ".json":
            try:
                data = json.loads(text)
            except json.JSONDecodeError as exc:
                raise VariantSpecError(f"--table {path}:{exc.lineno}:{exc.colno}: "
                                       f"invalid JSON: {exc.msg}") from None
            return _json_rows(data, str(path))
        if path.suffix.lower() in (".csv", ".tsv", ".txt"):
            return _csv_rows(text, str(path), "\t" if path.suffix.lower() == ".tsv" else ",")
        raise VariantSpecError(f"--table {path}: expected a .csv or .json file")
    return _json_rows(source, "table")


def _csv_rows(text: str, where: str, delimiter: str) -> list[tuple[str | None, dict[str, str]]]:
    reader = csv.reader(io.StringIO(text), delimiter=delimiter)
    rows = [r for r in reader if any(cell.strip() for cell in r)]
    if not rows:
        raise VariantSpecError(f"--table {where}: the table is empty")
    header = [h.strip() for h in rows[0]]
    for h in header:
        if h != "name":
            _check_name(h, f"--table {where}: column")
    if len(set(header)) != len(header):
        raise VariantSpecError(f"--table {where}: a column name is repeated")
    out: list[tuple[str | None, dict[str, str]]] = []
    for number, row in enumerate(rows[1:], start=2):
        if len(row) > len(header):
            raise VariantSpecError(f"--table {where}: row {number} has more cells "
                                   f"than the header")
        cells = {h: c.strip() for h, c in zip(header, row)}
        name = cells.pop("name", "") or None
        out.append((name, {k: v for k, v in cells.items() if v != ""}))
    if not out:
        raise VariantSpecError(f"--table {where}: a header but no rows")
    return out


def _json_rows(data: Any, where: str) -> list[tuple[str | None, dict[str, str]]]:
    if isinstance(data, Mapping) and "parameterSets" in data:
        sets = data["parameterSets"]
        if not isinstance(sets, Mapping) or not sets:
            raise VariantSpecError(f"--table {where}: `parameterSets` must map set names "
                                   "to parameters")
        items: list[tuple[str | None, Any]] = [(str(k), v) for k, v in sets.items()]
    elif isinstance(data, Sequence) and not isinstance(data, (str, bytes)):
        items = []
        for row in data:
            if not isinstance(row, Mapping):
                raise VariantSpecError(f"--table {where}: every row must be an object")
            row = dict(row)
            name = row.pop("name", None)
            items.append((None if name is None else value_text(name), row))
    else:
        raise VariantSpecError(f"--table {where}: expected a list of objects or OpenSCAD "
                               "Customizer parameter sets")
    if not items:
        raise VariantSpecError(f"--table {where}: no rows")
    out: list[tuple[str | None, dict[str, str]]] = []
    for name, row in items:
        if not isinstance(row, Mapping):
            raise VariantSpecError(f"--table {where}: set {name!r} must be an object")
        params: dict[str, str] = {}
        for key, value in row.items():
            _check_name(str(key), f"--table {where}")
            try:
                params[str(key)] = value_text(value)
            except VariantSpecError as exc:
                raise VariantSpecError(f"--table {where}: {key}: {exc}") from None
        out.append((name, params))
    return out


# ----------------------------------------------------------------------------- names

_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]+")


def _slug(text: str) -> str:
    text = text.strip().strip('"')
    text = text.replace("[", "").replace("]", "").replace(",", "x").replace(" ", "")
    return _UNSAFE.sub("_", text).strip("._") or "_"


def _auto_name(params: Mapping[str, str]) -> str:
    if not params:
        return "default"
    return "_".join(f"{k}-{_slug(v)}" for k, v in params.items())[:120]


def _check_variant_name(name: str) -> str:
    if (not name or name in (".", "..") or name.startswith(".") or "/" in name
            or "\\" in name or "\0" in name or name in RESERVED_NAMES or len(name) > 200):
        raise VariantSpecError(f"variant name {name!r} cannot be a folder name here "
                               "(no '/', no leading '.', not sweep.json/sweep.csv)")
    return name


def make_variants(axes: Sequence[tuple[str, list[str]]],
                  table: Sequence[tuple[str | None, dict[str, str]]] | None = None,
                  ) -> list[Variant]:
    """Every table row (or one empty row) times the product of the grid axes.

    Names: a table row's ``name`` (plus the grid part), else built from the parameters
    (``width-40_holes-true``); a repeated name gets ``-2``, ``-3``... in order.
    """
    rows = list(table) if table else [(None, {})]
    combos = list(itertools.product(*[values for _, values in axes])) if axes else [()]
    if len(rows) * len(combos) > _MAX_VARIANTS:
        raise VariantSpecError(f"{len(rows) * len(combos)} variants is too many "
                               f"(at most {_MAX_VARIANTS})")
    variants: list[Variant] = []
    used: dict[str, int] = {}
    for row_name, row in rows:
        for combo in combos:
            grid = {name: value for (name, _), value in zip(axes, combo)}
            params = {**row, **grid}
            if row_name is not None:
                base = _check_variant_name(row_name)
                if grid:
                    base = f"{base}_{_auto_name(grid)}"
            else:
                base = _auto_name(params)
            name = base
            if name in used:
                used[name] += 1
                name = f"{base}-{used[base]}"
            used.setdefault(name, 1)
            variants.append(Variant(_check_variant_name(name), params))
    return variants
