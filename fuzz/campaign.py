"""Run a fuzzing campaign: workers one after the other, outcomes counted, reproducers kept.

``python -m fuzz.campaign --seed 1 --scripts 40000 --mutations 3000 --meshes 2000
--out fuzz-out`` runs the cases of each kind in chunks, in one worker process at a time
(``python -m fuzz.worker``, address space limited to ``--memory-gb``). A worker that
dies (a signal, or an allocation failure the limit turned fatal) is blamed for the case
it had begun, and a new worker goes on from the next case; a worker silent for three
case time limits is killed (``hang``). A memory exhaustion, hang or signal is run again
alone in a fresh worker: if it does not repeat, the case counts with its standalone
outcome and is listed in ``OUT/reruns.jsonl`` (``clean_alone`` in the summary).
Everything not clean (any outcome but ``ok`` and ``error``) is written to
``OUT/failures.jsonl`` and, minimized (lines, then tokens, while the outcome stays the
same), to ``OUT/repro/``. ``OUT/summary.json`` holds the counts per kind and outcome and
the command that reproduces the run.
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import re
import resource
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

from fuzz.cases import KINDS, Case

ROOT = Path(__file__).resolve().parent.parent
CLEAN = ("ok", "error")

__all__ = ["run_range", "minimize", "judge", "main"]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.pop("CGDSL_DEBUG", None)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _limit(gb: float) -> Any:
    limit = int(gb * 1024**3)

    def apply() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    return apply


class _Worker:
    """One worker subprocess and a thread feeding its stdout lines into a queue."""

    def __init__(self, args: list[str], memory_gb: float, stdin: bool = False):
        self._stderr = tempfile.TemporaryFile()  # kept for the report of a failed start
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "fuzz.worker", *args], cwd=ROOT, env=_env(),
            stdin=subprocess.PIPE if stdin else subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=self._stderr, text=True, preexec_fn=_limit(memory_gb))
        self.lines: queue.Queue[str | None] = queue.Queue()
        threading.Thread(target=self._pump, daemon=True).start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put(line)
        self.lines.put(None)

    def next(self, timeout: float) -> str | None:
        """The next line; None at the end; raises queue.Empty after ``timeout``."""
        return self.lines.get(timeout=timeout)

    def stderr_tail(self, limit: int = 2000) -> str:
        self._stderr.seek(0)
        return self._stderr.read().decode("utf-8", "replace")[-limit:]

    def kill(self) -> int:
        if self.proc.poll() is None:
            self.proc.kill()
        return self.proc.wait()


def _death(code: int) -> str:
    # SIGKILL/SIGSEGV/SIGABRT under the address-space limit are crashes of native code
    return "signal" if code < 0 else "memory" if code == 137 else "signal"


def run_range(kind: str, seed: int, start: int, count: int, folder: Path, case_seconds: float,
              memory_gb: float, on_record: Any) -> None:
    """Run cases ``start .. start+count-1`` of ``kind``; ``on_record(record, case)``."""
    index = start
    end = start + count
    start_failures = 0
    while index < end:
        worker = _Worker([kind, str(seed), str(index), str(end - index), str(folder),
                          str(case_seconds)], memory_gb)
        begun: dict[str, Any] | None = None
        try:
            while True:
                try:
                    line = worker.next(timeout=case_seconds * 3 + 60)
                except queue.Empty:
                    worker.kill()
                    if begun is not None:
                        on_record({"kind": kind, "index": begun["begin"], "outcome": "hang",
                                   "detail": "the worker stopped answering"}, begun["case"])
                        index = begun["begin"] + 1
                    break
                if line is None:
                    code = worker.kill()
                    if begun is not None:  # died inside a case
                        on_record({"kind": kind, "index": begun["begin"], "outcome":
                                   _death(code), "detail": f"worker exit status {code}"},
                                  begun["case"])
                        index = begun["begin"] + 1
                    elif code != 0 and index < end:
                        # A worker that ends with an error outside any case (it could not
                        # start, or stopped between two cases: seen once, status 1, its
                        # stderr not kept then) is retried from the next case; only three
                        # such failures in a row stop the campaign.
                        start_failures += 1
                        if start_failures >= 3:
                            raise RuntimeError(
                                f"worker failed before any case (status {code}) three times "
                                f"at case {index}; its stderr: {worker.stderr_tail()}")
                        time.sleep(1)
                    else:
                        index = end
                    break
                data = json.loads(line)
                if "begin" in data:
                    begun = data
                    continue
                on_record(data, begun["case"] if begun else None)
                index = data["index"] + 1
                begun = None
                start_failures = 0
        finally:
            worker.kill()


# ---------------------------------------------------------------------------------------
# Minimization

_TOKEN = re.compile(r'"(?:[^"\\\n]|\\.)*"|[A-Za-z_]\w*|\d+\.?\d*(?:[eE][-+]?\d+)?|\s+|.',
                    re.DOTALL)


class _Replay:
    """A replay worker: evaluates case texts on demand (restarted when it dies)."""

    def __init__(self, folder: Path, case_seconds: float, memory_gb: float):
        self.args = (folder, case_seconds, memory_gb)
        self.worker: _Worker | None = None

    def outcome(self, case: Case) -> str:
        folder, seconds, gb = self.args
        if self.worker is None or self.worker.proc.poll() is not None:
            self.worker = _Worker(["replay", str(folder), str(seconds)], gb, stdin=True)
        assert self.worker.proc.stdin is not None
        try:
            self.worker.proc.stdin.write(json.dumps(case.__dict__) + "\n")
            self.worker.proc.stdin.flush()
            while True:
                line = self.worker.next(timeout=seconds * 3 + 60)
                if line is None:
                    code = self.worker.kill()
                    self.worker = None
                    return _death(code)
                data = json.loads(line)
                if "begin" not in data:
                    return str(data["outcome"])
        except (queue.Empty, BrokenPipeError):
            self.worker.kill()
            self.worker = None
            return "hang"

    def close(self) -> None:
        if self.worker is not None:
            self.worker.kill()


def _shrink(parts: list[str], join: str, keeps: Any, budget: list[int]) -> list[str]:
    """Delta debugging: drop chunks of ``parts`` while ``keeps(text)`` holds."""
    n = 2
    while len(parts) >= 2 and budget[0] > 0:
        size = max(1, len(parts) // n)
        removed = False
        for i in range(0, len(parts), size):
            trial = parts[:i] + parts[i + size:]
            budget[0] -= 1
            if trial and keeps(join.join(trial)):
                parts, removed = trial, True
                n = max(n - 1, 2)
                break
            if budget[0] <= 0:
                break
        if not removed:
            if size == 1:
                break
            n = min(len(parts), n * 2)
    return parts


def minimize(case: Case, outcome: str, replay: _Replay, attempts: int = 150,
             deadline: float | None = None) -> Case:
    """The smallest text found (lines, then tokens) with the same outcome."""
    budget = [attempts]

    def keeps(text: str) -> bool:
        if deadline is not None and time.time() > deadline:
            budget[0] = 0
            return False
        return replay.outcome(Case(case.kind, case.index, case.name, text, case.model)) \
            == outcome

    lines = _shrink(case.text.split("\n"), "\n", keeps, budget)
    tokens = _shrink(_TOKEN.findall("\n".join(lines)), "", keeps, budget)
    return Case(case.kind, case.index, case.name, "".join(tokens), case.model)


# ---------------------------------------------------------------------------------------


def _replay_failures(args: argparse.Namespace) -> int:
    """Re-run recorded failing cases; print old -> new outcome per case and the counts."""
    replay = _Replay(args.out / "work", args.case_seconds, args.memory_gb)
    now: Counter[str] = Counter()
    try:
        for line in args.replay.read_text().splitlines():
            record = json.loads(line)
            outcome = replay.outcome(Case(**record["case"]))
            now[outcome] += 1
            print(f"{record['kind']} {record['index']}: {record['outcome']} -> {outcome}")
    finally:
        replay.close()
    print(json.dumps(dict(sorted(now.items()))))
    return 0 if set(now) <= set(CLEAN) else 1


#: Outcomes that depend on the worker's history as well as on the case: a worker runs a
#: whole chunk of cases, and its address space (heap fragmentation, caches) and the
#: machine's load grow with it (native code that runs out of memory may also crash).
#: Such a case is run again alone, in a fresh worker.
RESOURCE = ("memory", "hang", "signal")


def _standalone(case: Case, folder: Path, case_seconds: float, memory_gb: float) -> str:
    """The outcome of ``case`` alone, in a fresh worker process."""
    replay = _Replay(folder, case_seconds, memory_gb)
    try:
        return replay.outcome(case)
    finally:
        replay.close()


def judge(record: dict[str, Any], case: dict[str, Any] | None,
          rerun: Any) -> tuple[dict[str, Any], str | None]:
    """The record to count, and the standalone outcome when a resource outcome did not
    repeat alone (``rerun(Case) -> outcome``). A memory exhaustion, hang or signal that
    repeats in a fresh worker stays; one that does not is counted with the fresh outcome and listed
    apart (``reruns.jsonl``): it says something about long-lived processes, not about
    the case."""
    if record["outcome"] not in RESOURCE or case is None:
        return record, None
    fresh = rerun(Case(**case))
    if fresh not in CLEAN:
        return record, None
    detail = f"{record['outcome']} after the worker's earlier cases, {fresh} alone: " \
        f"{record.get('detail', '')}"
    return {**record, "outcome": fresh, "detail": detail[:2000]}, fresh


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m fuzz.campaign", description=__doc__)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--scripts", type=int, default=40_000)
    parser.add_argument("--mutations", type=int, default=3_000)
    parser.add_argument("--meshes", type=int, default=2_000)
    parser.add_argument("--out", type=Path, default=Path("fuzz-out"))
    parser.add_argument("--case-seconds", type=float, default=20.0)
    parser.add_argument("--memory-gb", type=float, default=3.0)
    parser.add_argument("--chunk", type=int, default=2000,
                        help="cases per worker process (a fresh process limits drift)")
    parser.add_argument("--no-minimize", action="store_true")
    parser.add_argument("--minimize-seconds", type=float, default=900,
                        help="time for minimizing all reproducers together")
    parser.add_argument("--replay", type=Path, metavar="FAILURES.jsonl",
                        help="only re-run the cases of an earlier campaign's failures.jsonl "
                        "(have they been fixed?) and print their outcomes now")
    args = parser.parse_args(argv)
    if args.replay is not None:
        return _replay_failures(args)
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    (out / "repro").mkdir(exist_ok=True)
    counts: dict[str, Counter[str]] = {k: Counter() for k in KINDS}
    failures: list[tuple[dict[str, Any], Case]] = []
    started = time.time()
    summary_path = out / "summary.json"
    command = "python -m fuzz.campaign " + " ".join(
        f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
        if k not in ("no_minimize", "minimize_seconds"))

    standalone: Counter[str] = Counter()  # resource outcomes that did not repeat alone

    def write_summary(done: bool) -> None:
        summary = {"command": command, "seed": args.seed, "finished": done,
                   "seconds": round(time.time() - started, 1),
                   "counts": {k: dict(sorted(c.items())) for k, c in counts.items()},
                   "totals": {k: sum(c.values()) for k, c in counts.items()},
                   "not_clean": sum(n for c in counts.values() for o, n in c.items()
                                    if o not in CLEAN),
                   "clean_alone": dict(sorted(standalone.items()))}
        summary_path.write_text(json.dumps(summary, indent=2) + "\n")

    def rerun(case: Case) -> str:
        return _standalone(case, out / "rerun", args.case_seconds, args.memory_gb)

    with open(out / "failures.jsonl", "w") as failed, \
            open(out / "reruns.jsonl", "w") as reruns:
        def on_record(record: dict[str, Any], case: dict[str, Any] | None) -> None:
            first = record["outcome"]
            record, fresh = judge(record, case, rerun)
            if fresh is not None:
                standalone[first] += 1
                reruns.write(json.dumps({**record, "first": first, "case": case}) + "\n")
                reruns.flush()
            counts[record["kind"]][record["outcome"]] += 1
            if record["outcome"] not in CLEAN and case is not None:
                failures.append((record, Case(**case)))
                failed.write(json.dumps({**record, "case": case}) + "\n")
                failed.flush()
            if sum(counts[record["kind"]].values()) % 500 == 0:
                write_summary(False)

        for kind, total in (("mesh", args.meshes), ("script", args.scripts),
                            ("mutation", args.mutations)):
            for start in range(0, total, args.chunk):
                run_range(kind, args.seed, start, min(args.chunk, total - start),
                          out / "work", args.case_seconds, args.memory_gb, on_record)
                write_summary(False)
    if failures and not args.no_minimize:
        replay = _Replay(out / "work", args.case_seconds, args.memory_gb)
        deadline = time.time() + args.minimize_seconds
        try:
            for record, case in failures[:50]:
                if time.time() > deadline:
                    break
                # a slow outcome (hang, crash) costs up to a case limit per attempt
                slow = record["outcome"] in ("hang", "signal", "memory")
                small = minimize(case, record["outcome"], replay, attempts=12 if slow else 150,
                                 deadline=deadline)
                suffix = Path(case.name).suffix or ".cg"
                name = f"{record['outcome']}-{case.kind}-{case.index}{suffix}"
                (out / "repro" / name).write_bytes(small.text.encode("latin-1", "replace"))
        finally:
            replay.close()
    write_summary(True)
    print(summary_path.read_text())
    return 0 if not failures else 1


if __name__ == "__main__":
    sys.exit(main())
