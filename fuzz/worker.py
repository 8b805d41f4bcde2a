"""The fuzzing worker: evaluate a range of cases in this process, one JSON line each.

``python -m fuzz.worker KIND SEED START COUNT FOLDER [CASE_SECONDS]`` writes, for each
case, ``{"begin": i}`` and then its record to stdout (flushed), so that the parent knows
which case was running when the process died (a signal, or the address-space limit the
parent set). A case using more than CASE_SECONDS of CPU time is stopped by an alarm
(``hang``; CPU, not wall time: the machine is shared).

Outcomes: ``ok`` (evaluated; no NaN, no infinite geometry, no INF number the script did
not write), ``error`` (a user error located at ``FILE:LINE:COL`` for scripts, naming the
file for meshes), ``internal`` (an internal error or an exception escaping cgdsl),
``unlocated`` (a user error without its place), ``nonfinite``, ``memory`` (refused only
when an allocation failed), ``rawwarning`` (a Python RuntimeWarning reached the user),
``hang``; the parent adds ``signal`` and ``memory`` for dead workers.
"""

from __future__ import annotations

import json
import math
import re
import signal
import sys
import time
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from fuzz.cases import MODELS, Case, make_case
from tests import robustness_cases as rc

CASE_SECONDS = 20.0


class Hang(BaseException):
    """Raised by the alarm (a BaseException: no ``except Exception`` swallows it)."""


def _on_alarm(signum: int, frame: Any) -> None:
    raise Hang()


def _nonfinite(value: Any, inf_given: bool, depth: int = 0) -> str | None:
    if depth > 4:
        return None
    if isinstance(value, float):
        if math.isnan(value):
            return "NaN"
        return "INF from finite input" if math.isinf(value) and not inf_given else None
    if isinstance(value, tuple):
        for item in value[:2000]:
            where = _nonfinite(item, inf_given, depth + 1)
            if where:
                return where
        return None
    for attr in ("points", "vertices", "weights", "mesh"):
        sub = getattr(value, attr, None) if not isinstance(value, str) else None
        if isinstance(sub, np.ndarray) and sub.dtype.kind == "f" and sub.size:
            if not np.isfinite(sub).all():
                return f"non-finite {type(value).__name__}.{attr}"
        elif attr == "mesh" and sub is not None and not callable(sub):
            where = _nonfinite(sub, inf_given, depth + 1)
            if where:
                return where
    return None


def _classify_error(exc: Exception, rendered: str, label: str, kind: str) -> str:
    from cgdsl.eval.registry import InternalError

    if isinstance(exc, InternalError) or "internal error" in rendered:
        return "internal"
    if "out of memory" in rendered:
        return "memory"
    first = rendered.split("\n")[0]
    if kind == "mesh":
        return "error" if label in first else "unlocated"
    if re.match(re.escape(label) + r":\d+:\d+: error: ", first):
        return "error"
    return "unlocated"


class Runner:
    """Evaluates cases of one kind (the prelude is evaluated once per worker)."""

    def __init__(self, folder: Path):
        self.folder = folder
        folder.mkdir(parents=True, exist_ok=True)
        for name, content in rc.FILES.items():
            (folder / name).write_text(content)
        self.prelude = rc.load_prelude(folder)

    def run(self, case: Case, seconds: float = CASE_SECONDS) -> dict[str, Any]:
        from cgdsl.errors import CgdslError

        record: dict[str, Any] = {"kind": case.kind, "index": case.index}
        started = time.perf_counter()
        raw: list[str] = []
        # CPU time, not wall time: the machine is shared (a loaded machine is no hang);
        # the campaign's parent still kills a worker silent for three times as long
        signal.setitimer(signal.ITIMER_PROF, seconds)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    outcome, detail = self._evaluate(case)
                finally:
                    signal.setitimer(signal.ITIMER_PROF, 0)
                raw = [f"{w.category.__name__}: {w.message}" for w in caught
                       if issubclass(w.category, RuntimeWarning)]
        except Hang:
            outcome, detail = "hang", f"no answer within {seconds:g} s"
        except MemoryError:
            outcome, detail = "memory", "MemoryError escaped"
        except RecursionError:
            outcome, detail = "internal", "RecursionError escaped"
        except CgdslError as exc:  # escaped the renderer path (should not happen)
            outcome, detail = "internal", f"{type(exc).__name__}: {exc.message}"
        except Exception as exc:  # noqa: BLE001  (what the harness looks for)
            outcome, detail = "internal", f"{type(exc).__name__}: {exc}"
        finally:
            signal.setitimer(signal.ITIMER_PROF, 0)
        if outcome in ("ok", "error") and raw:
            outcome, detail = "rawwarning", raw[0]
        record.update(outcome=outcome, detail=(detail or "")[:2000],
                      seconds=round(time.perf_counter() - started, 3))
        return record

    def _evaluate(self, case: Case) -> tuple[str, str]:
        from cgdsl.errors import CgdslError
        from cgdsl.eval.diagnostics import render_error
        from cgdsl.eval.evaluator import Interpreter

        if case.kind == "mesh":
            return self._mesh(case)
        if case.kind == "script":
            used = [n for n in rc.PRELUDE_NAMES if re.search(rf"\b{n}\b", case.text)]
            header = " ".join(f"param {n} = undef;" for n in used)
            text = f"{header}\n{case.text}"
            interp = Interpreter({n: self.prelude[n] for n in used}, root=self.folder,
                                 strict_params=False)
            label, path = case.name, None
        else:
            text = case.text
            path = MODELS / case.name
            label = f"models/{case.name}"
            interp = Interpreter(root=MODELS)
        try:
            result = interp.run_source(text, label, path)
        except CgdslError as exc:
            rendered = render_error(exc, interp.sources)
            return _classify_error(exc, rendered, label, case.kind), rendered
        inf_given = "INF" in text or "inf" in text
        for name, value in result.names.items():
            where = _nonfinite(value, inf_given)
            if where:
                return "nonfinite", f"{name}: {where}"
        return "ok", ""

    def _mesh(self, case: Case) -> tuple[str, str]:
        """``cgdsl subdivide`` on the mesh, as a user runs it (in this process)."""
        import io
        from contextlib import redirect_stderr, redirect_stdout

        from cgdsl import cli

        path = self.folder / case.name
        path.write_bytes(case.text.encode("latin-1"))
        out = self.folder / "out.obj"
        out.unlink(missing_ok=True)
        scheme = ("catmull-clark", "doo-sabin", "affine-frame")[case.index % 3]
        stdout, stderr = io.StringIO(), io.StringIO()
        with redirect_stdout(stdout), redirect_stderr(stderr):
            code = cli.main(["subdivide", str(path), "--scheme", scheme, "--levels", "1",
                             "-o", str(out)])
        err = stderr.getvalue()
        first = next((line for line in err.split("\n") if "error" in line), "")
        if "Traceback" in err or "internal error" in err:
            return "internal", err
        if code == 0:
            from cgdsl.geometry.mesh_io import read_mesh

            where = _nonfinite(read_mesh(out), inf_given=False) if out.exists() else "no output"
            return ("nonfinite", where) if where else ("ok", "")
        if out.exists():
            return "internal", f"exit {code} but {out.name} was written: {err}"
        return ("error" if str(path) in first else "unlocated"), err


def _begin(case: Case) -> None:
    # the parent reads this if the process dies while the case runs
    print(json.dumps({"begin": case.index, "case": asdict(case)}), flush=True)


def main(argv: list[str]) -> int:
    import cgdsl.eval.builtins  # noqa: F401

    signal.signal(signal.SIGPROF, _on_alarm)
    if argv[0] == "replay":  # cases as JSON lines on stdin (the minimizer's)
        folder = Path(argv[1])
        seconds = float(argv[2]) if len(argv) > 2 else CASE_SECONDS
        runner = Runner(folder)
        for line in sys.stdin:
            case = Case(**json.loads(line))
            _begin(case)
            print(json.dumps(runner.run(case, seconds)), flush=True)
        return 0
    kind, seed, start, count, folder = argv[0], int(argv[1]), int(argv[2]), int(argv[3]), \
        Path(argv[4])
    seconds = float(argv[5]) if len(argv) > 5 else CASE_SECONDS
    runner = Runner(folder)
    for index in range(start, start + count):
        case = make_case(kind, seed, index, runner.prelude)
        _begin(case)
        print(json.dumps(runner.run(case, seconds)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
