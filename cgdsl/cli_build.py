"""``cgdsl build`` and ``cgdsl check`` as OpenSCAD users type them.

The options beyond the basic build (registered on the parsers by ``cgdsl.cli``):

* ``-o PATH``: a folder (existing, ending in ``/``, or without an extension) receives every
  export under its own name; a path with an extension is ONE file (the build's single
  export, or the one export whose extension matches); ``-o -`` writes that one file to
  stdout (echo output then goes to stderr).
* ``--export-format FMT``: the format of ``-o FILE`` / ``-o -`` (``stl``, ``binstl``,
  ``3mf``, ``obj``, ``off``, ``glb``, ``step``, ``svg``, ``dxf``, ``json``).
* ``-p FILE.json -P NAME``: an OpenSCAD Customizer parameter set (values as text, read
  like ``-D`` values; ``-D`` given as well wins).
* ``-d FILE.d``: a make dependency file: the written files depend on every script,
  imported file and mesh the build read.
* ``--keep-going``: write the exports of the scripts that succeeded (exit 1 if any failed).
* ``--report FILE.json``: written for failed builds too (the error, its location, what was
  not written) and by ``check``; gains bounding boxes, input files, per-export seconds.

Role: command-line adapter beside ``cgdsl.eval``; imports cgdsl.eval, cgdsl.geometry (for
writing) and cgdsl.errors. Must not import ``cgdsl.cli`` (which imports this module) nor
any module's private names; no lark, no kernel internals.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from contextlib import AbstractContextManager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

import cgdsl
from cgdsl.cli_signals import sigterm_cleans_up
from cgdsl.errors import CgdslError, Span
from cgdsl.eval.values import json_value
from cgdsl.terminal import for_stream

__all__ = [
    "UsageError",
    "add_build_arguments",
    "add_check_arguments",
    "customizer_defines",
    "output_target",
    "cmd_build",
    "cmd_check",
    "EXPORT_FORMATS",
]

EXIT_OK, EXIT_MODEL, EXIT_USAGE = 0, 1, 2

#: ``--export-format`` values and the file extension each one writes.
EXPORT_FORMATS = {"stl": ".stl", "binstl": ".stl", "3mf": ".3mf", "obj": ".obj", "off": ".off",
                  "glb": ".glb", "step": ".step", "stp": ".step", "svg": ".svg", "dxf": ".dxf",
                  "json": ".json"}

Progress = Callable[[int, str], AbstractContextManager[Callable[[str], None]]]


class UsageError(Exception):
    """A command-line mistake (exit code 2)."""


def add_build_arguments(build: argparse.ArgumentParser) -> None:
    """The OpenSCAD-style options of ``build`` (``-o`` and ``--report`` are cgdsl.cli's)."""
    build.add_argument("-p", dest="param_file", metavar="PARAMS.json",
                       help="OpenSCAD Customizer parameter file (with -P SET)")
    build.add_argument("-P", dest="param_set", metavar="SET",
                       help="the parameter set of -p to use")
    build.add_argument("-d", dest="deps", metavar="DEPS.d",
                       help="write a make dependency file (outputs: every file read)")
    build.add_argument("--export-format", metavar="FMT", choices=sorted(EXPORT_FORMATS),
                       help="format of -o FILE or -o - (default: from the extension)")
    build.add_argument("--keep-going", action="store_true",
                       help="write the exports of the scripts that succeeded (exit 1 if any "
                       "failed)")


def add_check_arguments(check: argparse.ArgumentParser) -> None:
    """The options ``check`` shares with ``build``: parameter sets and the report."""
    check.add_argument("-p", dest="param_file", metavar="PARAMS.json",
                       help="OpenSCAD Customizer parameter file (with -P SET)")
    check.add_argument("-P", dest="param_set", metavar="SET",
                       help="the parameter set of -p to use")
    check.add_argument("--report", metavar="REPORT.json", help="write a JSON check report")


# ---------------------------------------------------------------------------------------
# Parameters


def customizer_defines(path: Path, set_name: str | None) -> dict[str, str]:
    """The values of one parameter set of an OpenSCAD Customizer file, as ``-D`` texts.

    The file is ``{"parameterSets": {"NAME": {"param": "value", ...}}, "fileFormatVersion":
    "1"}``; values are text (numbers, ``true``, ``[1, 2]``, or a string parameter's text),
    read like ``-D`` values. Raises UsageError for a missing file, bad JSON or unknown set.
    """
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8-sig"))
    except FileNotFoundError:
        raise UsageError(f"-p {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"-p {path}: cannot read it ({exc})") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"-p {path}:{exc.lineno}:{exc.colno}: not JSON: {exc.msg}") from None
    sets = data.get("parameterSets") if isinstance(data, dict) else None
    if not isinstance(sets, dict):
        raise UsageError(f"-p {path}: not a Customizer file (no \"parameterSets\" object)")
    if set_name is None:
        names = ", ".join(repr(n) for n in sets) or "none"
        raise UsageError(f"-p {path} needs -P SET (sets: {names})")
    if set_name not in sets:
        names = ", ".join(repr(n) for n in sets) or "none"
        raise UsageError(f"-P {set_name!r}: {path} has no such parameter set (sets: {names})")
    chosen = sets[set_name]
    if not isinstance(chosen, dict):
        raise UsageError(f"-P {set_name!r}: the set is not an object of name: value")
    out: dict[str, str] = {}
    for name, value in chosen.items():
        if isinstance(value, bool):
            out[name] = "true" if value else "false"
        elif isinstance(value, (int, float)):
            out[name] = repr(value)
        elif isinstance(value, str):
            out[name] = value
        else:
            raise UsageError(f"-P {set_name!r}: value of {name!r} is not text: {value!r}")
    return out


def _defines(args: argparse.Namespace, parse_defines: Callable[[Sequence[str]], dict[str, str]]
             ) -> dict[str, str]:
    defines: dict[str, str] = {}
    if getattr(args, "param_file", None):
        defines.update(customizer_defines(Path(args.param_file), args.param_set))
    elif getattr(args, "param_set", None):
        raise UsageError("-P SET needs -p PARAMS.json")
    defines.update(parse_defines(args.defines))  # -D wins over the parameter set
    return defines


# ---------------------------------------------------------------------------------------
# Evaluation with the files read


@dataclass
class ScriptRun:
    """One script's evaluation: its result, or the error that stopped it."""

    file: str
    result: Any = None
    error: CgdslError | None = None
    inputs: list[str] = field(default_factory=list)
    partial: Any = None  # the interpreter, for what a failed run had recorded


def _interpreter_class() -> type:
    from cgdsl.eval.evaluator import Interpreter

    class Tracking(Interpreter):  # type: ignore[misc,valid-type]
        """An Interpreter that remembers every file it resolved (imports and meshes)."""

        def resolve_path(self, path: str, span: Span | None, must_exist: bool = True) -> Path:
            resolved = super().resolve_path(path, span, must_exist)
            self.files_read = getattr(self, "files_read", [])
            if resolved not in self.files_read:
                self.files_read.append(resolved)
            return resolved

    return Tracking


def _display_path(p: Path) -> str:
    try:
        return os.path.relpath(p)
    except ValueError:
        return str(p)


def evaluate_scripts(files: Sequence[str], defines: dict[str, str], limits: Any,
                     echo: Callable[[Any], None] | None, advance: Callable[[str], None],
                     err: Callable[[str], None]) -> tuple[list[ScriptRun], int]:
    """Evaluate every file (printing errors and warnings); returns the runs and exit code."""
    from cgdsl.eval.diagnostics import render_error, render_warning
    from cgdsl.eval.evaluator import ParamError
    from cgdsl.eval.registry import did_you_mean

    cls = _interpreter_class()
    runs: list[ScriptRun] = []
    code = EXIT_OK
    used: set[str] = set()
    declared: set[str] = set()
    for file in files:
        interp = cls(defines, limits, strict_params=False)
        interp.on_echo = echo
        run = ScriptRun(file, partial=interp)
        try:
            run.result = interp.run_file(file)
        except CgdslError as exc:
            for w in interp.warnings:
                err(render_warning(w.message, w.span, interp.sources))
            err(render_error(exc, interp.sources))
            run.error = exc
            code = max(code, EXIT_USAGE if isinstance(exc, ParamError) else EXIT_MODEL)
        else:
            for w in run.result.warnings:
                text = render_warning(w.message, w.span, run.result.sources)
                if w.count > 1:
                    text += f"\n      (repeated {w.count} times)"
                err(text)
        finally:
            used |= interp.used_overrides
            declared |= set(interp.param_values)
        seen = [Path(file).resolve()] + list(getattr(interp, "files_read", []))
        run.inputs = sorted({_display_path(p) for p in seen[1:]})
        run.inputs.insert(0, _display_path(seen[0]))
        runs.append(run)
        advance(file)
    unknown = sorted(set(defines) - used)
    if unknown and code == EXIT_OK:
        for name in unknown:
            hint = did_you_mean(name, sorted(declared))
            who = "the script has" if len(files) == 1 else "the scripts have"
            err(f"error: -D {name}: {who} no parameter `{name}`")
            if hint:
                err(f"  = hint: {hint}")
        code = EXIT_USAGE
    return runs, code


# ---------------------------------------------------------------------------------------
# Where the output goes


@dataclass(frozen=True)
class OutputTarget:
    """``-o``: a folder, one file, or stdout (``-`` ); ``ext`` is the file's format."""

    kind: str  # "folder" | "file" | "stdout"
    path: Path | None
    ext: str | None


def output_target(out: str, export_format: str | None) -> OutputTarget:
    """Read ``-o``: ``-`` is stdout; an existing folder, a path ending in a separator or a
    name without extension is a folder; any other path with an extension is one file."""
    fmt_ext = EXPORT_FORMATS[export_format] if export_format else None
    if out == "-":
        return OutputTarget("stdout", None, fmt_ext)
    path = Path(out)
    is_folder = (out.endswith(("/", os.sep)) or path.is_dir() or not path.suffix
                 or path.name in (".", ".."))
    if is_folder:
        if export_format:
            raise UsageError(f"--export-format needs -o FILE or -o -; {out} is a folder (its "
                             "files take the format of each export's name)")
        return OutputTarget("folder", path, None)
    from cgdsl.geometry.export import FORMATS

    ext = fmt_ext or path.suffix.lower()
    if ext not in FORMATS:
        raise UsageError(f"-o {out}: unknown format '{path.suffix}' (use one of "
                         f"{', '.join(sorted(FORMATS))}, a folder, or --export-format)")
    return OutputTarget("file", path, ext)


def _single_export(runs: Sequence[ScriptRun], target: OutputTarget, out: str) -> tuple[Any, Any]:
    """(run, export) of the one export ``-o FILE`` / ``-o -`` writes."""
    exports = [(run, exp) for run in runs if run.result is not None for exp in run.result.exports]
    if not exports:
        raise UsageError(f"-o {out}: the script exports nothing")
    if len(exports) == 1:
        return exports[0]
    matching = [(r, e) for r, e in exports if Path(e.name).suffix.lower() == target.ext]
    if len(matching) == 1:
        return matching[0]
    names = ", ".join(e.name for _, e in exports)
    raise UsageError(f"-o {out} is one file, but the build has {len(exports)} exports ({names})"
                     + (f", {len(matching)} of them {target.ext}" if matching else "")
                     + "; give a folder (-o DIR) to write them all")


# ---------------------------------------------------------------------------------------
# Reports


def _json_safe(value: Any) -> Any:
    """Report entries as JSON (numpy scalars and arrays to plain numbers)."""
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def _span_json(span: Span | None) -> Any:
    if span is None:
        return None
    return {"file": span.file, "line": span.line, "column": span.column}


def bounding_box(value: Any) -> list[list[float]] | None:
    """[[xmin, ymin(, zmin)], [xmax, ...]] of a geometry value, or None."""
    from cgdsl.model import ControlMesh, Polygon, Solid, Surface

    if isinstance(value, (list, tuple)):
        boxes = [b for b in (bounding_box(v) for v in value) if b is not None]
        if not boxes or len({len(b[0]) for b in boxes}) != 1:
            return None
        return [np.min([b[0] for b in boxes], axis=0).tolist(),
                np.max([b[1] for b in boxes], axis=0).tolist()]
    points = None
    if isinstance(value, Solid):
        points = value.vertices
    elif isinstance(value, Surface):
        points = value.mesh.vertices
    elif isinstance(value, ControlMesh):
        points = value.vertices
    elif isinstance(value, Polygon):
        points = value.points
    if points is None or len(points) == 0:
        return None
    pts = np.asarray(points, dtype=np.float64)
    return [pts.min(axis=0).tolist(), pts.max(axis=0).tolist()]


def _error_json(exc: CgdslError) -> dict[str, Any]:
    return {"type": type(exc).__name__, "message": exc.message, "hint": exc.hint,
            "at": _span_json(exc.span)}


def _script_entry(run: ScriptRun, written: dict[int, dict[str, Any]]) -> dict[str, Any]:
    src = run.result if run.result is not None else run.partial
    exports = run.result.exports if run.result is not None else list(run.partial.exports)
    entry: dict[str, Any] = {
        "file": run.file,
        "ok": run.error is None,
        "error": _error_json(run.error) if run.error is not None else None,
        "inputs": run.inputs,
        "params": json_value(run.result.params if run.result is not None
                         else run.partial.param_values),
        "exports": [],
        "not_written": [],
        "echoes": [{"text": e.text, "at": _span_json(e.span)} for e in src.echoes],
        "assertions": [{"passed": a.passed, "message": a.message, "at": _span_json(a.span)}
                       for a in src.assertions],
        "warnings": [{"message": w.message, "count": w.count, "at": _span_json(w.span)}
                     for w in src.warnings],
        "stats": json_value(run.result.stats) if run.result is not None else None,
    }
    for exp in exports:
        info = written.get(id(exp))
        item = {"name": exp.name, "at": _span_json(exp.span),
                "bounding_box": bounding_box(exp.value), "written": info is not None}
        if info is not None:
            item.update({k: v for k, v in info.items() if k not in item})
        else:
            entry["not_written"].append(exp.name)
        entry["exports"].append(_json_safe(item))
    return entry


def write_report(path: Path, command: str, runs: Sequence[ScriptRun], code: int,
                 written: dict[int, dict[str, Any]], error: CgdslError | None = None) -> None:
    """Write the JSON report atomically (also for failed builds)."""
    scripts = [_script_entry(run, written) for run in runs]
    report = {
        "cgdsl": cgdsl.__version__,
        "command": command,
        "ok": code == EXIT_OK,
        "exit_code": code,
        "error": _error_json(error) if error is not None else None,
        "written": [w["path"] for w in written.values()],
        "not_written": [f"{s['file']}: {n}" for s in scripts for n in s["not_written"]],
        "scripts": scripts,
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(_json_safe(report), indent=2, sort_keys=True) + "\n",
                   encoding="utf-8")
    os.replace(tmp, path)


def check_report_path(path: Path, out: Path | None) -> None:
    """A usage error unless ``path`` can be written (its folder is created if missing)."""
    if path.is_dir() or (out is not None and path.resolve() == out.resolve()):
        raise UsageError(f"--report {path}: is a folder, not a file name")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--report {path}: cannot create its folder ({exc.strerror or exc})"
                         ) from None
    probe = path.with_name(path.name + ".tmp")
    try:
        probe.open("w").close()
        probe.unlink()
    except OSError as exc:
        raise UsageError(f"--report {path}: cannot write there ({exc.strerror or exc})"
                         ) from None


def _make_escape(name: str) -> str:
    return name.replace("\\", "\\\\").replace(" ", "\\ ").replace("#", "\\#").replace("$", "$$")


def write_deps(path: Path, outputs: Sequence[str], inputs: Sequence[str]) -> None:
    """A make rule ``outputs: inputs`` (one per line, continued with backslashes)."""
    targets = " ".join(_make_escape(o) for o in outputs)
    prereq = "".join(f" \\\n  {_make_escape(i)}" for i in inputs)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(f"{targets}:{prereq}\n", encoding="utf-8")
    os.replace(tmp, path)


# ---------------------------------------------------------------------------------------
# Commands


def _echo_printer(stream: TextIO) -> Callable[[Any], None]:
    def echo(e: Any) -> None:
        where = f"{e.span.file}:{e.span.line}: " if e.span else ""
        print(for_stream(f"{where}echo: {e.text}", stream), file=stream, flush=True)

    return echo


def _err(text: str) -> None:
    print(for_stream(text, sys.stderr), file=sys.stderr)


def _write_one(run: ScriptRun, exp: Any, target: OutputTarget) -> dict[str, Any]:
    """Write one export to ``-o FILE`` or stdout (staged, then renamed / copied)."""
    from cgdsl.errors import ExportError
    from cgdsl.geometry.export import write_export

    ext = target.ext or Path(exp.name).suffix.lower()  # -o - without --export-format
    same_format = Path(exp.name).suffix.lower() == ext
    options = dict(exp.options) if same_format else {}
    base = target.path.parent if target.path is not None else Path(tempfile.gettempdir())
    try:
        base.mkdir(parents=True, exist_ok=True)
        staging = Path(tempfile.mkdtemp(prefix=".cgdsl-staging-", dir=base))
    except OSError as exc:
        raise ExportError(f"cannot write into {base}: {exc.strerror or exc}") from None
    try:
        tmp = staging / ("out" + ext)
        started = time.perf_counter()
        try:
            info = write_export(exp.value, tmp, options)
        except ExportError as exc:
            raise ExportError(exc.message, exp.span, exc.hint) from None
        seconds = time.perf_counter() - started
        if target.kind == "stdout":
            data = tmp.read_bytes()
            sys.stdout.flush()
            sys.stdout.buffer.write(data)
            sys.stdout.buffer.flush()
            where = "-"
        else:
            assert target.path is not None
            try:
                os.replace(tmp, target.path)
            except OSError as exc:
                raise ExportError(f"cannot write {target.path}: {exc.strerror or exc}"
                                  ) from None
            where = str(target.path)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    report = {"name": exp.name, "path": where, "script": run.file, "seconds": round(seconds, 6)}
    report.update({k: v for k, v in (info or {}).items() if k not in report})
    return report


def _write_folder(good: Sequence[ScriptRun], out: Path, keep_going: bool,
                  advance: Callable[[str], None], written: dict[int, dict[str, Any]],
                  max_bytes: int | None = None) -> list[tuple[ScriptRun, CgdslError]]:
    """Write into a folder: all or nothing, or per script with ``keep_going``."""
    from cgdsl.eval.build import write_all

    failures: list[tuple[ScriptRun, CgdslError]] = []
    groups = [list(good)] if not keep_going else [[r] for r in good]
    claimed: dict[str, str] = {}
    for group in groups:
        if keep_going:
            # names claimed by an earlier script: write_all checks only within one call
            clash = [e for r in group for e in r.result.exports if e.name in claimed]
            if clash:
                from cgdsl.errors import ExportError

                e = clash[0]
                failures.append((group[0], ExportError(
                    f"`{e.name}` is exported by two scripts ({claimed[e.name]})", e.span)))
                continue
        results = [r.result for r in group]
        clock = [time.perf_counter()]
        seconds: dict[str, float] = {}

        def on_file(name: str, clock: list[float] = clock,
                    seconds: dict[str, float] = seconds) -> None:
            now = time.perf_counter()
            seconds[name] = round(now - clock[0], 6)
            clock[0] = now
            advance(name)

        try:
            write_all(results, out, on_file=on_file, max_bytes=max_bytes)
        except CgdslError as exc:
            failures.append((group[0], exc))
            continue
        for run in group:
            for exp, info in zip(run.result.exports, run.result.written):
                info = dict(info)
                info["seconds"] = seconds.get(info["name"])
                written[id(exp)] = info
                claimed[exp.name] = run.file
    return failures


def cmd_build(args: argparse.Namespace, *, limits: Any, progress: Progress,
              parse_defines: Callable[[Sequence[str]], dict[str, str]]) -> int:
    """``cgdsl build``: evaluate, write, report; returns the exit code."""
    from cgdsl.eval.diagnostics import render_error, render_warning

    defines = _defines(args, parse_defines)
    target = output_target(args.out, args.export_format)
    report_path = Path(args.report) if args.report else None
    if report_path is not None:
        check_report_path(report_path, target.path if target.kind == "folder" else None)
    to_stdout = target.kind == "stdout"
    out_stream = sys.stderr if to_stdout else sys.stdout
    echo = None if args.quiet else _echo_printer(out_stream)
    with progress(len(args.files), "evaluating") as advance:
        runs, code = evaluate_scripts(args.files, defines, limits, echo, advance, _err)
    written: dict[int, dict[str, Any]] = {}

    def finish(code: int, error: CgdslError | None = None) -> int:
        if report_path is not None:
            try:
                write_report(report_path, "build", runs, code, written, error)
            except OSError as exc:
                _err(f"error: cannot write the report {report_path}: {exc.strerror or exc}")
                return max(code, EXIT_MODEL)
        return code

    if code == EXIT_USAGE or (code != EXIT_OK and not args.keep_going):
        _err("nothing written: fix the errors above")
        return finish(code)
    good = [r for r in runs if r.result is not None]
    failures: list[tuple[ScriptRun, CgdslError]] = []
    if target.kind == "folder":
        assert target.path is not None
        n_exports = sum(len(r.result.exports) for r in good)
        with progress(n_exports, "writing") as advance, sigterm_cleans_up():
            failures = _write_folder(good, target.path, args.keep_going, advance, written,
                                     getattr(limits, "max_output_bytes", None))
    else:
        try:
            run, exp = _single_export(good, target, args.out)
        except UsageError as exc:
            if report_path is not None:
                write_report(report_path, "build", runs, EXIT_USAGE, written)
            raise exc from None
        try:
            with sigterm_cleans_up():
                written[id(exp)] = _write_one(run, exp, target)
        except CgdslError as exc:
            failures.append((run, exc))
    for run, exc in failures:
        sources = dict(run.result.sources) if run.result is not None else {}
        for r in good:
            sources.update(r.result.sources)
        _err(render_error(exc, sources))
        if run.error is None:
            run.error = exc
    for r in good:
        for w in r.result.warnings:
            if w.span is not None and w.message.startswith("export:"):
                _err(render_warning(w.message, w.span, r.result.sources))
    if failures and not args.keep_going:
        _err("nothing written")
        return finish(EXIT_MODEL, failures[0][1])
    if not args.quiet:
        for info in written.values():
            if info["path"] != "-":
                print(for_stream(f"wrote {info['path']}", out_stream), file=out_stream)
        if not written and not failures and code == EXIT_OK:
            print("nothing to write: the scripts export nothing", file=out_stream)
    if code != EXIT_OK or failures:
        failed = [r.file for r in runs if r.error is not None]
        _err(f"--keep-going: {len(failed)} of {len(runs)} scripts failed "
             f"({', '.join(failed)}); the others were written")
        code = EXIT_MODEL
    if args.deps and written:
        outputs = [w["path"] for w in written.values() if w["path"] != "-"]
        inputs = list(dict.fromkeys(i for r in runs if r.error is None for i in r.inputs))
        if outputs:
            try:
                write_deps(Path(args.deps), outputs, inputs)
            except OSError as exc:
                _err(f"error: cannot write the dependency file {args.deps}: "
                     f"{exc.strerror or exc}")
                code = EXIT_MODEL
    return finish(code)


def cmd_check(args: argparse.Namespace, *, limits: Any, progress: Progress,
              parse_defines: Callable[[Sequence[str]], dict[str, str]]) -> int:
    """``cgdsl check``: evaluate and run assertions, write nothing but the report."""
    defines = _defines(args, parse_defines)
    report_path = Path(args.report) if getattr(args, "report", None) else None
    if report_path is not None:
        check_report_path(report_path, None)
    echo = None if args.quiet else _echo_printer(sys.stdout)
    with progress(len(args.files), "checking") as advance:
        runs, code = evaluate_scripts(args.files, defines, limits, echo, advance, _err)
    if not args.quiet and code == EXIT_OK:
        for run in runs:
            r = run.result
            passed = sum(1 for a in r.assertions if a.passed)
            line = (f"ok: {r.file} ({passed} assertion{'s' if passed != 1 else ''} passed, "
                    f"{len(r.exports)} export{'s' if len(r.exports) != 1 else ''})")
            print(for_stream(line, sys.stdout), flush=True)
    if report_path is not None:
        try:
            write_report(report_path, "check", runs, code, {})
        except OSError as exc:
            _err(f"error: cannot write the report {report_path}: {exc.strerror or exc}")
            return max(code, EXIT_MODEL)
    return code
