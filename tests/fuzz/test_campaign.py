"""A fixed-seed slice of the fuzzing campaign (fuzz/): every case a clean outcome.

The slice (about 400 cases of the three kinds, one worker process, under the campaign's
address-space limit) must have no outcome other than ``ok`` and ``error`` (a located
user error): no internal error, unlocated error, non-finite result, raw warning, hang,
memory exhaustion or signal. The generated scripts call every registered builtin.
"""

from __future__ import annotations

import json
from pathlib import Path

from fuzz import campaign
from fuzz.cases import mesh_case, mutation_case, script_case

SLICE = ["--seed", "20261224", "--scripts", "300", "--mutations", "60", "--meshes", "60",
         "--chunk", "500", "--case-seconds", "30"]


def test_fixed_seed_slice_is_clean(tmp_path: Path) -> None:
    code = campaign.main([*SLICE, "--out", str(tmp_path / "fuzz")])
    summary = json.loads((tmp_path / "fuzz" / "summary.json").read_text())
    assert summary["totals"] == {"script": 300, "mutation": 60, "mesh": 60}, summary
    failures = (tmp_path / "fuzz" / "failures.jsonl").read_text().splitlines()
    assert summary["not_clean"] == 0 and code == 0, "\n".join(failures[:10])
    for kind in ("script", "mutation", "mesh"):
        # both outcomes occur: the cases are neither all refused nor all accepted
        assert set(summary["counts"][kind]) == {"ok", "error"}, summary


def test_cases_are_deterministic_and_cover_every_builtin() -> None:
    import cgdsl.eval.builtins  # noqa: F401
    from cgdsl.eval.registry import BUILTINS

    assert script_case(3, 17).text == script_case(3, 17).text
    assert mutation_case(3, 5) == mutation_case(3, 5)
    assert mesh_case(3, 9) == mesh_case(3, 9)
    first_calls = {script_case(1, i).text.split("(", 1)[0].removeprefix("v0 = ")
                   for i in range(len(BUILTINS))}
    assert first_calls == set(BUILTINS)


def test_a_resource_outcome_is_judged_alone_in_a_fresh_worker(tmp_path: Path) -> None:
    # A worker runs a chunk of cases; its address space grows with their history (a
    # comment-only mutation of models/section_query.cg, 1.1 GB alone, ran out of the
    # campaign's 3 GB after a thousand other models). Such outcomes are re-run alone.
    from fuzz.cases import Case

    case = {"kind": "script", "index": 7, "name": "case.cg", "text": "v = 1 + 1;\n",
            "model": None}
    seen: list[Case] = []

    def fresh(outcome: str):
        def rerun(c: Case) -> str:
            seen.append(c)
            return outcome
        return rerun

    memory = {"kind": "script", "index": 7, "outcome": "memory", "detail": "MemoryError"}
    record, alone = campaign.judge(memory, case, fresh("error"))
    assert (record["outcome"], alone) == ("error", "error") and seen[-1].text == case["text"]
    assert record["detail"].startswith("memory after the worker's earlier cases, error alone")
    record, alone = campaign.judge(memory, case, fresh("memory"))  # repeats: it stays
    assert (record, alone) == (memory, None)
    internal = {**memory, "outcome": "internal"}
    n = len(seen)
    assert campaign.judge(internal, case, fresh("ok")) == (internal, None)
    assert len(seen) == n  # only resource outcomes are re-run

    # the real thing: a clean case alone is clean; a slow one stays a hang
    folder = tmp_path / "rerun"
    assert campaign._standalone(Case(**case), folder, 30.0, 3.0) == "ok"
    slow = Case("script", 8, "case.cg", "s = sum([for (i = [0 : 1999999]) i * i]);\n")
    assert campaign._standalone(slow, folder, 0.2, 3.0) == "hang"


def test_a_worker_that_cannot_start_is_retried_then_reported_with_its_stderr(
    tmp_path: Path,
) -> None:
    # 40 MB of address space: the worker's interpreter cannot even import numpy.
    records: list[dict] = []
    try:
        campaign.run_range("script", 1, 0, 3, tmp_path, 20.0, 0.04,
                           lambda record, case: records.append(record))
    except RuntimeError as exc:
        message = str(exc)
    else:
        raise AssertionError("a worker that cannot start must stop the campaign")
    assert "three times at case 0" in message
    assert "Error" in message  # the worker's own stderr (MemoryError / ImportError) is kept
    assert records == []
