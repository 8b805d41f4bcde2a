"""The viewer's server over real HTTP on 127.0.0.1: state, GLB (checked by trimesh),
reload on save of the script and of an imported file, errors keep the last good model,
parameter posts rebuild, no files outside the bundled page are served."""

from __future__ import annotations

import json
import threading
import time
import urllib.request
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import trimesh

from cgdsl.viewer.server import ViewerState, serve


def _get(url: str) -> bytes:
    with urllib.request.urlopen(url, timeout=30) as r:  # noqa: S310  (loopback)
        return r.read()


def _state(base: str) -> dict:
    return json.loads(_get(base + "/api/state"))


def _wait(pred: Callable[[], bool], what: str, timeout: float = 60.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture()
def viewer(tmp_path: Path) -> Iterator[tuple[str, Path, ViewerState]]:
    lib = tmp_path / "lib.cg"
    lib.write_text("function size() = 10;\n")
    script = tmp_path / "part.cg"
    script.write_text('import "lib.cg" as lib;\nparam n = 3;\necho("n is", n);\n'
                      'export(cube([lib.size(), n, 2]), "p.stl");\n')
    state = ViewerState(script)
    box: dict = {}
    ready = threading.Event()

    def on_ready(server) -> None:
        box["server"] = server
        ready.set()

    t = threading.Thread(target=serve, args=(state, 0, on_ready), daemon=True)
    t.start()
    assert ready.wait(30)
    base = f"http://127.0.0.1:{box['server'].server_address[1]}"
    _wait(lambda: _state(base).get("version", 0) >= 1, "the first build")
    yield base, script, state
    box["server"].shutdown()
    t.join(10)


def _touch_write(path: Path, text: str) -> None:
    old = path.stat().st_mtime_ns
    path.write_text(text)
    # coarse file-system clocks: make sure the stamp moves
    if path.stat().st_mtime_ns == old:
        import os

        os.utime(path, ns=(old + 10_000_000, old + 10_000_000))


def test_state_and_model(viewer, tmp_path: Path) -> None:
    base, script, _ = viewer
    st = _state(base)
    assert st["ok"] and st["error"] is None
    assert st["echoes"] == [f"{script}:3: echo: n is 3"]
    assert [p["name"] for p in st["params"]] == ["n"]
    assert str(tmp_path / "lib.cg") in st["files"]
    glb = tmp_path / "m.glb"
    glb.write_bytes(_get(base + "/api/model.glb"))
    mesh = trimesh.load(glb, force="mesh")
    # a 10 x 3 x 2 mm box in metres (glTF): x 10 mm, y (up) 2 mm, z 3 mm
    ext = mesh.bounds[1] - mesh.bounds[0]
    assert ext == pytest.approx([0.010, 0.002, 0.003], abs=1e-7)


def test_reload_on_save_of_script_and_import(viewer) -> None:
    base, script, _ = viewer
    v0 = _state(base)["model_version"]
    _touch_write(script, script.read_text().replace("cube([lib.size(), n, 2])",
                                                    "cube([lib.size(), n, 4])"))
    _wait(lambda: _state(base)["model_version"] > v0, "a rebuild after saving the script")
    v1 = _state(base)["model_version"]
    lib = script.parent / "lib.cg"
    _touch_write(lib, "function size() = 20;\n")
    _wait(lambda: _state(base)["model_version"] > v1, "a rebuild after saving the import")


def test_error_keeps_the_last_model_and_has_a_location(viewer) -> None:
    base, script, _ = viewer
    good = _get(base + "/api/model.glb")
    v0 = _state(base)["version"]
    _touch_write(script, "param n = 3;\nx = ;\n")
    _wait(lambda: _state(base)["version"] > v0, "a build after the bad save")
    st = _state(base)
    assert not st["ok"]
    assert st["error_location"]["line"] == 2 and st["error"].startswith(f"{script}:2:")
    assert _get(base + "/api/model.glb") == good


def test_param_post_rebuilds_with_the_value(viewer) -> None:
    base, _, _ = viewer
    v0 = _state(base)["version"]
    req = urllib.request.Request(base + "/api/params", data=json.dumps({"n": 7}).encode(),
                                 headers={"Content-Type": "application/json"}, method="POST")
    urllib.request.urlopen(req, timeout=30).read()  # noqa: S310
    _wait(lambda: _state(base)["version"] > v0, "a rebuild after the parameter post")
    st = _state(base)
    assert st["ok"] and st["params"][0]["value"] == 7
    assert st["echoes"][0].endswith("echo: n is 7")


def test_only_the_bundled_files_are_served(viewer) -> None:
    base, _, _ = viewer
    assert b"importmap" in _get(base + "/")
    assert _get(base + "/static/three/build/three.module.js").startswith(b"/**")
    for bad in ("/static/../server.py", "/static/%2e%2e/server.py", "/etc/passwd"):
        with pytest.raises(urllib.error.HTTPError) as info:
            _get(base + bad)
        assert info.value.code == 404


def test_an_internal_error_is_shown_and_the_viewer_goes_on(viewer, monkeypatch) -> None:
    import cgdsl.render.evaluate as ev

    base, script, state = viewer
    good = _get(base + "/api/model.glb")

    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr(ev, "evaluate_for_display", broken)
    v0 = _state(base)["version"]
    state.request_build()
    _wait(lambda: _state(base)["version"] > v0, "the failed build")
    st = _state(base)
    assert not st["ok"] and "internal error: RuntimeError: boom" in st["error"]
    assert _get(base + "/api/model.glb") == good
    monkeypatch.undo()
    v1 = st["version"]
    _touch_write(script, script.read_text() + "\n")
    _wait(lambda: _state(base)["version"] > v1 and _state(base)["ok"], "a good build again")


def test_other_hosts_and_form_posts_are_refused(viewer) -> None:
    base, _, _ = viewer
    req = urllib.request.Request(base + "/api/state", headers={"Host": "evil.example:80"})
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(req, timeout=30)  # noqa: S310  (loopback)
    assert info.value.code == 403
    form = urllib.request.Request(base + "/api/params", data=b"n=7", method="POST",
                                  headers={"Content-Type": "application/x-www-form-urlencoded"})
    with pytest.raises(urllib.error.HTTPError) as info:
        urllib.request.urlopen(form, timeout=30)  # noqa: S310
    assert info.value.code == 415
    assert _state(base)["params"][0]["value"] == 3
