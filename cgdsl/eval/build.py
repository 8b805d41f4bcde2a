"""The build step: write a script's recorded exports into an output folder.

All-or-nothing: every export of every script is first written into a staging folder
inside the output folder (keeping its file name, so the bytes do not depend on a
temporary name), and only when all succeeded are they renamed into place. A failure
leaves the output folder as it was. Exports are confined to the output folder.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from pathlib import Path, PurePosixPath
from typing import Any

from cgdsl.errors import BudgetError, ExportError, Span
from cgdsl.eval.builtins.core import check_export_name
from cgdsl.eval.evaluator import EvalResult, Limits, WarningRecord, guarded_call
from cgdsl.eval.staging import PREFIX, is_staging_path, staging_folder

__all__ = ["write_exports", "write_all"]


class _WarningSink:
    """Collects exporter warnings at the export call's span."""

    def __init__(self) -> None:
        self.records: list[tuple[str, Span | None]] = []

    def warn(self, message: str, span: Span | None) -> None:
        self.records.append((message, span))


def _load_writer() -> Callable[[Any, Path, dict[str, Any]], dict[str, Any]]:
    try:
        from cgdsl.geometry.export import write_export
    except ImportError as exc:
        raise ExportError(f"the exporters are not available ({exc})") from None
    return write_export


def write_all(
    results: Sequence[EvalResult],
    out_dir: Path,
    on_file: Callable[[str], None] | None = None,
    max_bytes: int | None = None,
) -> list[dict[str, Any]]:
    """Write the exports of several evaluated scripts into ``out_dir``, all or nothing.

    ``max_bytes`` bounds the bytes written in all (checked after each file; default
    ``Limits().max_output_bytes``): over it, the build fails and writes nothing.

    Returns one report dict per written file (also appended to each result's
    ``written``). Raises ExportError (at the export call's span) on any failure,
    after removing whatever was staged.
    """
    out_dir = Path(out_dir)
    if is_staging_path(Path(os.path.abspath(out_dir))):
        raise ExportError(f"the output folder {out_dir} is inside a cgdsl staging folder "
                          f"({PREFIX}*, removed by the next build there): use another -o")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExportError(f"cannot create the output folder {out_dir}: {exc.strerror}") from None
    root = out_dir.resolve()
    claimed: dict[str, Span | None] = {}
    for result in results:
        for exp in result.exports:
            name = check_export_name(exp.name)
            target = (root / name).resolve()
            if not target.is_relative_to(root):
                raise ExportError(f"export {name} leaves the output folder", exp.span)
            if name in claimed:
                other = claimed[name]
                where = f" ({other.file}:{other.line})" if other else ""
                raise ExportError(f"`{name}` is exported by two scripts{where}", exp.span)
            claimed[name] = exp.span
    if not claimed:
        return []
    write_export = _load_writer()
    # a new staging folder (stale ones of killed builds are removed first)
    cleanup = ExitStack()
    try:
        staging = cleanup.enter_context(staging_folder(root))
    except OSError as exc:
        raise ExportError(f"cannot write into {out_dir}: {exc.strerror or exc}") from None
    reports: list[dict[str, Any]] = []
    staged: list[tuple[Path, Path]] = []
    budget = Limits().max_output_bytes if max_bytes is None else max_bytes
    written = 0
    try:
        for result in results:
            sink = _WarningSink()
            for exp in result.exports:
                name = check_export_name(exp.name)
                tmp = staging / name
                tmp.parent.mkdir(parents=True, exist_ok=True)
                info = guarded_call(
                    sink, "export", exp.span,  # type: ignore[arg-type]
                    lambda exp=exp, tmp=tmp: write_export(exp.value, tmp, dict(exp.options)),
                    convert=False,
                )
                written += _size_of(tmp)
                if written > budget:
                    raise BudgetError(
                        f"export: the build would write more than {budget:,} bytes", exp.span,
                        "raise the budget with --max-output-bytes")
                report = {"name": name, "path": str(out_dir / name), "script": result.file}
                if isinstance(info, dict):
                    report.update({k: v for k, v in info.items() if k not in report})
                elif info is not None and hasattr(info, "items"):
                    report.update(dict(info.items()))
                reports.append(report)
                result.written.append(report)
                staged.append((tmp, root / name))
                # Files a writer puts beside its file (an OBJ's MTL) move with it.
                for extra in report.get("extra_files", ()):
                    rel = str(PurePosixPath(name).parent / extra)
                    if rel in claimed:
                        raise ExportError(f"`{name}` writes `{rel}`, which is exported too",
                                          exp.span)
                    staged.append((tmp.parent / extra, root / rel))
                if on_file is not None:
                    on_file(name)
            for message, span in sink.records:
                result.warnings.append(WarningRecord(message, span))
        for tmp, target in staged:
            try:
                target.parent.mkdir(parents=True, exist_ok=True)
                os.replace(tmp, target)
            except OSError as exc:
                raise ExportError(f"cannot write {target}: {exc.strerror or exc}") from None
    except BaseException:
        for result in results:
            result.written.clear()
        raise
    finally:
        cleanup.close()
    return reports


def _size_of(path: Path) -> int:
    """Bytes of a written file (or of all files below a written folder)."""
    try:
        if path.is_dir():
            return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())
        return path.stat().st_size
    except OSError:
        return 0


def write_exports(result: EvalResult, out_dir: Path) -> list[dict[str, Any]]:
    """Write one evaluated script's exports into ``out_dir`` (all or nothing)."""
    return write_all([result], out_dir)
