"""Sweeps end to end (cgdsl.batch.runner): local executors, failures, the cache, tables.

Every output is compared byte for byte with a plain ``cgdsl build -D ...`` of the same
parameters; volumes and boxes with the analytic box of the model (sweep_models).
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import pytest
from sweep_models import ASSERT_LINE, EXPORTS, LIB_CUBE, plain_build, write_model

import cgdsl
from cgdsl.batch import SweepUsageError
from cgdsl.batch.jobs import REPORT_NAME

GRID = {"width": [20, 30], "holes": [True, False]}
NAMES = ["width-20_holes-true", "width-20_holes-false", "width-30_holes-true",
         "width-30_holes-false"]


@pytest.fixture(scope="module")
def model(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, dict[str, bytes]]]:
    """The model and the plain builds of the four GRID variants, by variant name."""
    root = tmp_path_factory.mktemp("model")
    script = write_model(root)
    plain = {}
    for name in NAMES:
        w, h = name.split("_")
        params = {"width": w.split("-")[1], "holes": h.split("-")[1]}
        plain[name] = plain_build(script, params, root / "plain" / name)
    return script, plain


def _same_as_plain(out: Path, plain: dict[str, dict[str, bytes]]) -> None:
    for name, files in plain.items():
        got = {p.name: p.read_bytes() for p in (out / name).iterdir()
               if p.name != REPORT_NAME}
        assert sorted(got) == sorted(EXPORTS)
        for f in EXPORTS:
            assert got[f] == files[f], f"{name}/{f} differs from the plain build"


def test_local_pool_matches_plain_builds_and_writes_the_summary(model, tmp_path: Path) -> None:
    script, plain = model
    out = tmp_path / "out"
    rows = cgdsl.sweep(script, grid=GRID, jobs=2, out_dir=out, cache=False)
    assert [r["name"] for r in rows] == NAMES
    assert all(r["status"] == "ok" and not r["cached"] for r in rows)
    _same_as_plain(out, plain)
    for r in rows:
        w = float(r["params"]["width"])
        assert r["bbox"] == [[0.0, 0.0, 0.0], [w, 10.0, 3.0]]
        if r["params"]["holes"] == "false":
            assert r["volume"] == pytest.approx(10 * w * 3, rel=1e-12)
        else:  # minus a 3 mm prism inscribed in the r = 2 circle, >= 5 sides
            assert 10 * w * 3 - 3 * math.pi * 4 < r["volume"] < \
                10 * w * 3 - 3 * 2.5 * 4 * math.sin(math.radians(72))
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["variants"] == 4 and summary["ok"] == 4 and summary["failed"] == 0
    assert summary["rows"] == json.loads(json.dumps(rows))
    assert summary["executor"] == "2 local processes"
    with (out / "sweep.csv").open(newline="") as fh:
        table = list(csv.DictReader(fh))
    assert [t["name"] for t in table] == NAMES
    assert [t["width"] for t in table] == ["20", "20", "30", "30"]
    assert table[1]["status"] == "ok" and float(table[1]["volume"]) == pytest.approx(600)
    assert table[3]["files"].split(";") == [f"width-30_holes-false/{f}" for f in EXPORTS]
    report = json.loads((out / NAMES[0] / REPORT_NAME).read_text())
    assert report["params"] == {"width": "20", "holes": "true"}
    assert [e["name"] for e in report["script"]["exports"]] == list(EXPORTS)
    assert report["script"]["assertions"][0]["passed"] is True


def test_a_failing_variant_is_reported_at_its_place_and_the_others_are_written(
        model, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    script, plain = model
    monkeypatch.chdir(script.parent)
    out = tmp_path / "out"
    (out / "width-150").mkdir(parents=True)
    (out / "width-150" / "part.stl").write_bytes(b"stale")  # from an earlier run
    rows = cgdsl.sweep("part.cg", table=[{"width": 150}, {"width": 20, "holes": True},
                                         {"thick": 0}], jobs=1, out_dir=out, cache=False)
    bad, good, lib = rows
    assert bad["status"] == "failed"
    assert bad["error"] == (f"part.cg:{ASSERT_LINE}:1: error: assertion failed: "
                            "width must stay below 100")
    assert lib["error"].startswith(f"lib/parts.cg:{LIB_CUBE[0]}:{LIB_CUBE[1]}: error: ")
    assert good["status"] == "ok"
    for f in EXPORTS:
        assert (out / "width-20_holes-true" / f).read_bytes() == \
            plain["width-20_holes-true"][f]
    # a failed variant's folder holds only its report (no stale part)
    assert sorted(p.name for p in (out / "width-150").iterdir()) == [REPORT_NAME]
    report = json.loads((out / "width-150" / REPORT_NAME).read_text())
    assert report["status"] == "failed" and "^^^" in report["error_text"]
    assert json.loads((out / "sweep.json").read_text())["failed"] == 2


def test_cache_hits_write_the_same_bytes_without_evaluating(model, tmp_path: Path) -> None:
    script, plain = model
    out = tmp_path / "out"
    first = cgdsl.sweep(script, grid=GRID, jobs=1, out_dir=out)
    assert not any(r["cached"] for r in first)
    assert json.loads((out / "sweep.json").read_text())["cache"]["misses"] == 4
    for name in NAMES:
        shutil.rmtree(out / name)
    # every variant is a hit, so no executor is started: a scheduler nobody listens on
    # would fail any evaluation
    second = cgdsl.sweep(script, grid=GRID, executor="dask", scheduler="tcp://127.0.0.1:9",
                         out_dir=out)
    assert all(r["cached"] and r["status"] == "ok" for r in second)
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["cache"]["hits"] == 4 and summary["cache"]["misses"] == 0
    assert summary["executor"].startswith("nothing")
    assert json.loads((out / NAMES[0] / REPORT_NAME).read_text())["cached"] is True
    _same_as_plain(out, plain)
    assert [r["volume"] for r in second] == [r["volume"] for r in first]


def test_the_key_follows_every_input_and_a_damaged_entry_is_rebuilt(tmp_path: Path) -> None:
    src = tmp_path / "src"
    src.mkdir()
    script = write_model(src)
    out = tmp_path / "out"
    cache = tmp_path / "cache"
    grid = {"width": [20]}
    assert not cgdsl.sweep(script, grid=grid, jobs=1, out_dir=out, cache=cache)[0]["cached"]
    assert cgdsl.sweep(script, grid=grid, jobs=1, out_dir=out, cache=cache)[0]["cached"]
    # another parameter value, an edited mesh, an edited library: misses
    assert not cgdsl.sweep(script, grid={"width": [21]}, jobs=1, out_dir=out,
                           cache=cache)[0]["cached"]
    cage = (src / "cage.obj").read_text()
    (src / "cage.obj").write_text(cage.replace("v 1 1 1", "v 1 1 1.5"))
    row = cgdsl.sweep(script, grid=grid, jobs=1, out_dir=out, cache=cache)[0]
    assert not row["cached"]
    (src / "lib" / "parts.cg").write_text((src / "lib" / "parts.cg").read_text() + "\n")
    assert not cgdsl.sweep(script, grid=grid, jobs=1, out_dir=out, cache=cache)[0]["cached"]
    assert cgdsl.sweep(script, grid=grid, jobs=1, out_dir=out, cache=cache)[0]["cached"]
    # damage the stored STL: detected, rebuilt, and the output is the real build
    key = json.loads((out / "width-20" / REPORT_NAME).read_text())["cache_key"]
    stored = cache / key[:2] / key / "files" / "part.stl"
    stored.write_bytes(b"damaged")
    row = cgdsl.sweep(script, grid=grid, jobs=1, out_dir=out, cache=cache)[0]
    assert not row["cached"]
    expected = plain_build(script, {"width": "20"}, tmp_path / "plain")
    assert (out / "width-20" / "part.stl").read_bytes() == expected["part.stl"]
    assert cgdsl.sweep(script, grid=grid, jobs=1, out_dir=out, cache=cache)[0]["cached"]


def test_tables_csv_json_and_customizer(model, tmp_path: Path) -> None:
    script, plain = model
    (tmp_path / "v.csv").write_text("name,width,holes\nnarrow,20,false\n")
    (tmp_path / "v.json").write_text(json.dumps([{"name": "narrow", "width": 20,
                                                  "holes": False}]))
    (tmp_path / "c.json").write_text(json.dumps({
        "parameterSets": {"narrow": {"width": "20", "holes": "false"}},
        "fileFormatVersion": "1"}))
    for table in ("v.csv", "v.json", "c.json"):
        out = tmp_path / table.replace(".", "_")
        rows = cgdsl.sweep(script, table=tmp_path / table, jobs=1, out_dir=out, cache=False)
        assert [(r["name"], r["status"]) for r in rows] == [("narrow", "ok")], table
        for f in EXPORTS:
            assert (out / "narrow" / f).read_bytes() == plain["width-20_holes-false"][f]


def test_unknown_parameters_and_bad_options_are_usage_errors(model, tmp_path: Path) -> None:
    script, _ = model
    with pytest.raises(SweepUsageError, match="did you mean `width`"):
        cgdsl.sweep(script, grid={"widht": [1]}, out_dir=tmp_path)
    with pytest.raises(SweepUsageError, match="needs --scheduler"):
        cgdsl.sweep(script, grid={"width": [1]}, executor="dask", out_dir=tmp_path,
                    cache=False)
    with pytest.raises(SweepUsageError):
        cgdsl.sweep(script, grid={"width": [1]}, jobs=0, out_dir=tmp_path)
    assert not (tmp_path / "sweep.json").exists()
