"""Jobs: one variant as plain data, and the one function every executor runs.

:func:`collect_inputs` reads a script and, found statically, every ``.cg`` file it
imports (transitively) and every file named by a string literal that exists in the
script's folder tree (meshes for ``import_mesh``, knot files...; export names are left
out). A :class:`Job` carries those bytes with the parameters, so a worker needs only cgdsl
installed, not the files. :func:`run_job` lays the files out in a private temporary
folder, evaluates the script with the parameters (exactly as ``cgdsl build -D`` does),
writes the exports with the build step and returns their bytes in a :class:`JobResult`;
it never raises for a model error (the rendered ``FILE:LINE:COL: error: ...`` comes back
in the result, with the paths the user knows, not the temporary ones).

Imports the evaluator, the build step and the geometry adapters; never the executors,
the CLI or Dask.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import tempfile
import time
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Any

from cgdsl.errors import CgdslError, ImportFailed, Span, SyntaxError_
from cgdsl.eval.evaluator import Interpreter, Limits
from cgdsl.eval.values import json_value
from cgdsl.grammar import ast
from cgdsl.version import __version__

__all__ = [
    "Inputs",
    "Job",
    "JobResult",
    "collect_inputs",
    "library_versions",
    "run_job",
    "warm_modules",
    "REPORT_NAME",
]

#: The per-variant report, written beside the variant's exports.
REPORT_NAME = "cgdsl-report.json"

#: Distributions whose versions can change the bytes a build writes.
_LIBRARIES = ("lark", "numpy", "scipy", "trimesh", "manifold3d", "ezdxf", "fonttools",
              "svgelements", "pillow", "cadquery-ocp", "cadquery-ocp-novtk")


def library_versions() -> dict[str, str | None]:
    """cgdsl's, Python's and the geometry libraries' versions (None: not installed)."""
    out: dict[str, str | None] = {"cgdsl": __version__,
                                  "python": "{}.{}".format(*sys.version_info[:2])}
    for dist in _LIBRARIES:
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = None
    return out


def _label(path: Path) -> str:
    """The label the evaluator gives an imported file (relative to the cwd if inside it)."""
    try:
        label = os.path.relpath(path)
    except ValueError:
        return str(path)
    return str(path) if label.startswith("..") else label


@dataclass(frozen=True)
class Inputs:
    """What a script needs, read once on the submitting side.

    Attributes:
        script: the script's file name inside ``root``.
        label: the script's label in messages (the path as the user gave it).
        root: the script's folder (imports and file reads are confined to it).
        files: every shipped file, by path relative to ``root`` (script included).
        labels: the label each shipped ``.cg`` file has in messages on this machine.
        declared: the ``param`` names of the script (None when it does not parse).
        outputs: the export names written as literals in the script.
    """

    script: str
    label: str
    root: Path
    files: dict[str, bytes]
    labels: dict[str, str]
    declared: tuple[str, ...] | None
    outputs: tuple[str, ...] = ()


def _walk(node: Any, skip: set[int], found: list[ast.String | ast.Import]) -> None:
    if isinstance(node, (ast.String, ast.Import)):
        found.append(node)
        if isinstance(node, ast.String):
            return
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
            node.func.id == "export":
        # export(value, "name.ext", ...): the name is an output, not an input
        for i, arg in enumerate(node.args):
            if (arg.name == "name" or (arg.name is None and i == 1)) and \
                    isinstance(arg.value, ast.String):
                skip.add(id(arg.value))
    if isinstance(node, tuple):
        for item in node:
            _walk(item, skip, found)
    elif dataclasses.is_dataclass(node) and not isinstance(node, type):
        for f in dataclasses.fields(node):
            if f.name != "span":
                _walk(getattr(node, f.name), skip, found)


def collect_inputs(path: str | Path) -> Inputs:
    """The script at ``path`` and every file it imports or names, as bytes.

    Raises:
        ImportFailed: the script cannot be read.
    """
    from cgdsl.grammar.parser import parse

    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ImportFailed(f"no such file: {path}") from None
    except OSError as exc:
        raise ImportFailed(f"cannot read {path}: {exc.strerror or exc}") from None
    main = path.resolve()
    root = main.parent
    files: dict[str, bytes] = {main.name: raw}
    labels: dict[str, str] = {main.name: str(path)}
    declared: tuple[str, ...] | None = None
    outputs: list[str] = []
    todo: list[tuple[Path, bytes, bool]] = [(main, raw, True)]
    seen: set[Path] = {main}
    while todo:
        file, data, is_main = todo.pop()
        try:
            program = parse(data.decode("utf-8-sig"), labels[file.relative_to(root).as_posix()])
        except (SyntaxError_, UnicodeDecodeError):
            continue  # the job reports it, at its place
        if is_main:
            declared = tuple(s.name for s in program.statements
                             if isinstance(s, ast.ParamDecl))
        skip: set[int] = set()
        found: list[ast.String | ast.Import] = []
        _walk(program.statements, skip, found)
        for node in found:
            if id(node) in skip:
                if is_main and isinstance(node, ast.String):
                    outputs.append(node.value)
                continue
            name = node.path if isinstance(node, ast.Import) else node.value
            if not name or "\0" in name or Path(name).is_absolute() or len(name) > 1000:
                continue
            target = (file.parent / name).resolve()
            if target in seen or not target.is_relative_to(root) or not target.is_file():
                continue
            seen.add(target)
            try:
                content = target.read_bytes()
            except OSError:
                continue  # the job reports it when the script reads it
            rel = target.relative_to(root).as_posix()
            files[rel] = content
            if isinstance(node, ast.Import):
                labels[rel] = _label(target)
                todo.append((target, content, False))
    return Inputs(main.name, str(path), root, dict(sorted(files.items())), labels, declared,
                  tuple(outputs))


def warm_modules(outputs: tuple[str, ...] = ()) -> list[str]:
    """The modules a worker imports before its first job (OCP only for STEP output)."""
    import importlib.util

    names = ["cgdsl.batch.jobs", "cgdsl.eval.builtins", "cgdsl.eval.build",
             "cgdsl.geometry.export"]
    if any(o.lower().endswith((".step", ".stp")) for o in outputs):
        names.append("cgdsl.geometry.step_exact")
        if importlib.util.find_spec("OCP") is not None:
            names.append("OCP")  # ~2 s to load: paid once per pool, not once per worker
    return names


@dataclass(frozen=True)
class Job:
    """One variant, ready to ship: plain data only (str, bytes, dicts of them).

    Attributes:
        name: the variant's name (its folder).
        script: the script's file name in ``files``.
        files: the script and every file it imports or reads, relative to its folder.
        labels: the label of each shipped ``.cg`` file in messages (the submitter's).
        folder: the script's folder as the submitter names it (for messages).
        params: ``-D`` texts by parameter name.
        max_steps: the evaluation step budget (None: the default).
        key: the cache key of this job (recorded in its report).
        versions: the submitter's :func:`library_versions` (a worker must match them).
    """

    name: str
    script: str
    files: dict[str, bytes]
    labels: dict[str, str]
    folder: str
    params: dict[str, str]
    max_steps: int | None = None
    key: str = ""
    versions: dict[str, str | None] = field(default_factory=dict)

    def to_data(self) -> dict[str, Any]:
        """The job as a dict of plain values (for transports that should need no cgdsl)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_data(cls, data: dict[str, Any]) -> Job:
        """The job from :meth:`to_data`."""
        return cls(**data)


@dataclass
class JobResult:
    """What a job produced: the exported files' bytes and a report, or an error.

    Attributes:
        name: the variant's name.
        ok: True when every export was written.
        error: the first line of the error (``FILE:LINE:COL: error: ...``), if any.
        error_text: the full rendered error (source line, caret, hint).
        files: export name -> bytes (empty on error).
        report: the variant's report (JSON-ready).
        volume: the volume of the first closed 3D export, if any.
        bbox: ``[[xmin, ymin, zmin], [xmax, ymax, zmax]]`` of the 3D exports, if any.
        seconds: wall time of evaluation and writing on the worker.
        cpu_seconds: the CPU time the worker process spent on it (all its threads).
        worker: the worker's host name and process id.
    """

    name: str
    ok: bool
    error: str | None = None
    error_text: str | None = None
    files: dict[str, bytes] = field(default_factory=dict)
    report: dict[str, Any] = field(default_factory=dict)
    volume: float | None = None
    bbox: list[list[float]] | None = None
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    worker: str = ""

    def to_data(self) -> dict[str, Any]:
        """The result as a dict of plain values."""
        return dataclasses.asdict(self)

    @classmethod
    def from_data(cls, data: dict[str, Any]) -> JobResult:
        """The result from :meth:`to_data`."""
        return cls(**data)


def run_job(job: Job) -> JobResult:
    """Evaluate one job and return its files and report; never raises for model errors.

    The same function runs in this process, in a pool worker and on a Dask worker.
    """
    started = time.perf_counter()
    cpu = time.process_time()
    try:
        result = _run(job)
    except CgdslError as exc:  # outside the script (versions, files): no span
        result = _failure(job, f"error: {exc.message}", f"error: {exc.message}", [])
    except Exception as exc:  # a bug: reported on the variant, the others go on
        text = f"internal error: {type(exc).__name__}: {exc}"
        result = _failure(job, text, text, [])
    result.seconds = round(time.perf_counter() - started, 6)
    result.cpu_seconds = round(time.process_time() - cpu, 6)
    result.worker = f"{_hostname()}:{os.getpid()}"
    return result


def _hostname() -> str:
    try:
        return os.uname().nodename
    except AttributeError:  # pragma: no cover (not POSIX)
        return "localhost"


def _failure(job: Job, error: str, text: str, warnings: list[dict[str, Any]],
             extra: dict[str, Any] | None = None) -> JobResult:
    report = {"cgdsl": __version__, "variant": job.name, "params": dict(job.params),
              "status": "failed", "error": error, "error_text": text, "cache_key": job.key,
              "warnings": warnings, **(extra or {})}
    return JobResult(job.name, False, error, text, report=report)


class _Relabel:
    """Maps the temporary folder's labels and paths back to the submitter's."""

    def __init__(self, src: Path, job: Job):
        self.src = str(src)
        self.folder = job.folder
        self.labels = {_label(src / rel): lab for rel, lab in job.labels.items()}
        self.labels[job.labels[job.script]] = job.labels[job.script]

    def text(self, text: str | None) -> str | None:
        if text is None:
            return None
        return text.replace(self.src + os.sep, "").replace(self.src, self.folder)

    def span(self, span: Span | None) -> Span | None:
        if span is None or span.file not in self.labels:
            return span
        return dataclasses.replace(span, file=self.labels[span.file])

    def sources(self, sources: dict[str, str]) -> dict[str, str]:
        return {self.labels.get(k, k): v for k, v in sources.items()}


def _span_json(span: Span | None) -> dict[str, Any] | None:
    if span is None:
        return None
    return {"file": span.file, "line": span.line, "column": span.column}


def _run(job: Job) -> JobResult:
    from cgdsl.eval.build import write_exports
    from cgdsl.eval.diagnostics import render_error

    here = library_versions()
    if job.versions and job.versions != here:
        diff = ", ".join(f"{k} {here.get(k)} (submitter {v})"
                         for k, v in job.versions.items() if here.get(k) != v)
        raise CgdslError(f"this worker's versions differ from the submitter's: {diff}; "
                         "install the same versions on every worker")
    with tempfile.TemporaryDirectory(prefix="cgdsl-job-") as tmp:
        src = Path(tmp).resolve() / "src"
        out = Path(tmp).resolve() / "out"
        for rel, data in job.files.items():
            target = src / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
        relabel = _Relabel(src, job)
        limits = Limits() if job.max_steps is None else Limits(max_steps=job.max_steps)
        interp = _ShippedInterpreter(job.params, limits, strict_params=True)
        script = src / job.script
        label = job.labels[job.script]
        try:
            try:
                text = job.files[job.script].decode("utf-8-sig")
            except UnicodeDecodeError:
                interp.run_file(script)  # raises the evaluator's own not-UTF-8 error
                raise AssertionError("unreachable") from None
            result = interp.run_source(text, label, script)
            written = write_exports(result, out)
        except CgdslError as exc:
            exc.span = relabel.span(exc.span)
            exc.message = relabel.text(exc.message) or ""
            exc.hint = relabel.text(exc.hint)
            rendered = render_error(exc, relabel.sources(interp.sources))
            warnings = [{"message": relabel.text(w.message), "count": w.count,
                         "at": _span_json(relabel.span(w.span))} for w in interp.warnings]
            return _failure(job, rendered.split("\n", 1)[0], rendered, warnings)
        files: dict[str, bytes] = {}
        exports: list[dict[str, Any]] = []
        for rep in written:
            files[rep["name"]] = (out / rep["name"]).read_bytes()
            entry = {k: json_value(v) for k, v in rep.items() if k != "path"}
            entry["script"] = label
            exports.append(entry)
        volume, bbox = _measure(result.exports, written)
        report = {
            "cgdsl": __version__,
            "variant": job.name,
            "params": dict(job.params),
            "status": "ok",
            "cache_key": job.key,
            "script": {
                "file": label,
                "params": json_value(result.params),
                "exports": exports,
                "echoes": [{"text": e.text, "at": _span_json(relabel.span(e.span))}
                           for e in result.echoes],
                "assertions": [{"passed": a.passed, "message": a.message,
                                "at": _span_json(relabel.span(a.span))}
                               for a in result.assertions],
                "warnings": [{"message": relabel.text(w.message), "count": w.count,
                              "at": _span_json(relabel.span(w.span))}
                             for w in result.warnings],
                "stats": json_value(result.stats),
            },
            "volume": volume,
            "bbox": bbox,
        }
        return JobResult(job.name, True, files=files, report=report, volume=volume,
                         bbox=bbox)


class _ShippedInterpreter(Interpreter):
    """The evaluator, with a hint for a file the sweep did not ship."""

    def resolve_path(self, path: str, span: Span | None, must_exist: bool = True) -> Path:
        try:
            return super().resolve_path(path, span, must_exist)
        except ImportFailed as exc:
            if must_exist and exc.message.startswith("no such file"):
                exc.hint = ("a sweep ships the files named by string literals in the "
                            "script and its imports; a file name computed at run time "
                            "is not shipped: write it out as a literal")
            raise


def _measure(exports: list[Any], written: list[dict[str, Any]]
             ) -> tuple[float | None, list[list[float]] | None]:
    """The first reported volume and the bounding box of every 3D export."""
    import numpy as np

    from cgdsl.geometry.meshes import as_triangles
    from cgdsl.model import ControlMesh, Solid, Surface

    volume = next((float(r["volume"]) for r in written
                   if isinstance(r.get("volume"), (int, float))), None)
    lo: np.ndarray | None = None
    hi: np.ndarray | None = None

    def parts(value: Any) -> list[Any]:
        if isinstance(value, (list, tuple)):
            return [p for v in value for p in parts(v)]
        return [value] if isinstance(value, (Solid, Surface, ControlMesh)) else []

    for exp in exports:
        for part in parts(exp.value):
            try:
                v = np.asarray(as_triangles(part)[0], dtype=float)
            except CgdslError:
                continue
            if v.ndim != 2 or v.shape[0] == 0 or v.shape[1] < 3:
                continue
            a, b = v[:, :3].min(axis=0), v[:, :3].max(axis=0)
            lo = a if lo is None else np.minimum(lo, a)
            hi = b if hi is None else np.maximum(hi, b)
    bbox = None if lo is None or hi is None else [lo.tolist(), hi.tolist()]
    return volume, bbox
