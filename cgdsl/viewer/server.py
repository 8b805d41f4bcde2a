"""The viewer's server: a builder thread, a file watcher and a loopback HTTP server.

* The builder evaluates the script (with the page's parameter overrides) whenever asked,
  turns the result into one GLB (parts + overlay line nodes) and bumps ``version``. On an
  error it keeps the last good model and records the error.
* The watcher polls the modification times of the script and every file it imported
  (every 0.2 s) and asks for a rebuild on a change.
* HTTP (127.0.0.1 only; requests naming another host are refused, parameter posts must
  be JSON): ``/`` the page, ``/static/...`` its files, ``/api/state`` JSON,
  ``/api/model.glb`` the last good model, ``POST /api/params`` new overrides.

Must not import cgdsl.kernel.
"""

from __future__ import annotations

import json
import mimetypes
import threading
import time
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

__all__ = ["ViewerState", "make_server", "serve"]

STATIC = Path(__file__).resolve().parent / "static"
POLL_SECONDS = 0.2


def _param_entry(name: str, value: Any) -> dict[str, Any]:
    if isinstance(value, bool):
        kind = "bool"
    elif isinstance(value, (int, float)):
        kind = "number"
    elif isinstance(value, str):
        kind = "string"
    else:
        kind = "list"
    try:
        plain = json.loads(json.dumps(value, default=lambda x: list(x)))
    except (TypeError, ValueError):
        plain = str(value)
    return {"name": name, "type": kind, "value": plain}


def _as_source(value: Any) -> str:
    """A JSON value from the page -> .cg source text for an override."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float, str, list)):
        return json.dumps(value)
    raise ValueError(f"unsupported parameter value {value!r}")


class ViewerState:
    """The model being viewed; thread-safe (one lock)."""

    def __init__(self, path: Path, defines: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        self.overrides: dict[str, str] = dict(defines or {})
        self.lock = threading.Lock()
        self.wake = threading.Condition(self.lock)
        self.dirty = True
        self.stopping = False
        self.version = 0          # bumps on every build, good or bad
        self.model_version = 0    # the build that made the current GLB
        self.glb: bytes | None = None
        self.state: dict[str, Any] = {"version": 0, "building": True}
        self.watched: dict[Path, float | None] = {}

    # -- building ------------------------------------------------------------------
    def request_build(self) -> None:
        with self.wake:
            self.dirty = True
            self.wake.notify_all()

    def build_once(self) -> None:
        from cgdsl.render.evaluate import evaluate_for_display
        from cgdsl.render.glb import glb_bytes
        from cgdsl.render.scene import SHOW_LAYERS, build_scene, feature_edges

        with self.lock:
            overrides = dict(self.overrides)
            stamps = {p: _mtime(p) for p in self.watched} or {self.path: _mtime(self.path)}
        started = time.perf_counter()
        try:
            outcome = evaluate_for_display(self.path, overrides)
        except Exception as exc:  # noqa: BLE001  (a bug of ours: shown, the viewer goes on)
            from cgdsl.render.evaluate import Outcome

            outcome = Outcome(error=f"internal error: {type(exc).__name__}: {exc} (this is a "
                              "bug in cgdsl)", files=[self.path])
        glb = None
        stats: dict[str, Any] = {}
        if outcome.error is None:
            try:
                scene = build_scene(outcome.values, frozenset(SHOW_LAYERS))
                edges = [feature_edges(m) for m in scene.meshes]
                glb = glb_bytes(scene.meshes, scene.lines + edges)
                stats = {"parts": len(scene.meshes), "triangles": scene.n_triangles,
                         "vertices": int(sum(len(m.vertices) for m in scene.meshes))}
                if not scene.meshes and not scene.lines:
                    outcome.warnings.append(f"{self.path}: warning: the script exports "
                                            "no geometry")
            except Exception as exc:  # noqa: BLE001  (shown on the page, not a crash)
                outcome.error = f"internal error while preparing the model: {exc}"
        with self.lock:
            self.version += 1
            if glb is not None:
                self.glb = glb
                self.model_version = self.version
                self.last_stats = stats
            # watch every file of this run (the script and its imports), keep the stamps
            # taken before the run so a save during it triggers another
            files = {Path(p) for p in outcome.files} | {self.path}
            self.watched = {p: stamps.get(p, _mtime(p)) for p in files}
            self.state = {
                "version": self.version,
                "model_version": self.model_version,
                "ok": outcome.error is None,
                "error": outcome.error,
                "error_location": outcome.error_location,
                "echoes": outcome.echoes,
                "warnings": outcome.warnings,
                "params": [_param_entry(k, v) for k, v in outcome.params.items()],
                "overrides": dict(self.overrides),
                "file": str(self.path),
                "files": [str(p) for p in sorted(files)],
                "stats": getattr(self, "last_stats", {}),
                "seconds": round(time.perf_counter() - started, 3),
                "building": False,
            }

    def builder_loop(self) -> None:
        while True:
            with self.wake:
                while not self.dirty and not self.stopping:
                    self.wake.wait()
                if self.stopping:
                    return
                self.dirty = False
            self.build_once()

    def watcher_loop(self) -> None:
        while True:
            with self.lock:
                if self.stopping:
                    return
                watched = dict(self.watched)
            if any(_mtime(p) != m for p, m in watched.items()):
                with self.lock:
                    self.watched = {p: _mtime(p) for p in watched}
                self.request_build()
            time.sleep(POLL_SECONDS)

    def set_params(self, values: dict[str, Any]) -> None:
        with self.lock:
            for name, value in values.items():
                if value is None:
                    self.overrides.pop(name, None)
                else:
                    self.overrides[str(name)] = _as_source(value)
        self.request_build()

    def stop(self) -> None:
        with self.wake:
            self.stopping = True
            self.wake.notify_all()


def _mtime(p: Path) -> float | None:
    try:
        return p.stat().st_mtime_ns / 1e9
    except OSError:
        return None


class _Handler(BaseHTTPRequestHandler):
    server_version = "cgdsl-view"
    viewer: ViewerState  # set on the subclass made per server

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
        pass  # quiet: the terminal shows the script's own output

    def _send(self, status: int, body: bytes, ctype: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", ctype)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, data: Any, status: int = 200) -> None:
        self._send(status, json.dumps(data).encode("utf-8"), "application/json")

    def _host_ok(self) -> bool:
        """Only pages of this server (DNS rebinding: another site's name pointed at
        127.0.0.1 arrives with its own Host header)."""
        host = (self.headers.get("Host") or "").rsplit(":", 1)[0].strip("[]").lower()
        if host in ("127.0.0.1", "localhost", "::1"):
            return True
        self._send(HTTPStatus.FORBIDDEN, b"forbidden host", "text/plain")
        return False

    def do_GET(self) -> None:  # noqa: N802
        if not self._host_ok():
            return
        path = urlparse(self.path).path
        v = self.viewer
        if path in ("/", "/index.html"):
            return self._static("index.html")
        if path.startswith("/static/"):
            return self._static(path[len("/static/"):])
        if path == "/api/state":
            with v.lock:
                return self._json(v.state)
        if path == "/api/model.glb":
            with v.lock:
                glb = v.glb
            if glb is None:
                return self._send(HTTPStatus.NOT_FOUND, b"no model yet", "text/plain")
            return self._send(200, glb, "model/gltf-binary")
        self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")

    def do_POST(self) -> None:  # noqa: N802
        if not self._host_ok():
            return
        path = urlparse(self.path).path
        if path != "/api/params":
            return self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")
        # JSON only: a cross-site form cannot send it without a preflight we never answer
        if (self.headers.get("Content-Type") or "").split(";")[0].strip() != "application/json":
            return self._json({"error": "expected application/json"},
                              HTTPStatus.UNSUPPORTED_MEDIA_TYPE)
        try:
            n = int(self.headers.get("Content-Length", "0"))
            data = json.loads(self.rfile.read(min(n, 1 << 20)) or b"{}")
            if not isinstance(data, dict):
                raise ValueError("expected an object")
            self.viewer.set_params(data)
        except (ValueError, json.JSONDecodeError) as exc:
            return self._json({"error": str(exc)}, HTTPStatus.BAD_REQUEST)
        self._json({"ok": True})

    def _static(self, rel: str) -> None:
        target = (STATIC / rel).resolve()
        if STATIC not in target.parents or not target.is_file():
            return self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")
        ctype = mimetypes.guess_type(target.name)[0] or "application/octet-stream"
        if target.suffix == ".js":
            ctype = "text/javascript"
        self._send(200, target.read_bytes(), ctype)


def make_server(state: ViewerState, port: int = 0) -> ThreadingHTTPServer:
    """An HTTP server on 127.0.0.1:port (0: a free port) for ``state``."""
    handler = type("Handler", (_Handler,), {"viewer": state})
    server = ThreadingHTTPServer(("127.0.0.1", port), handler)
    server.daemon_threads = True
    return server


def serve(state: ViewerState, port: int = 0, ready: Any = None) -> None:
    """Run builder, watcher and server until KeyboardInterrupt / ``state.stop()``."""
    server = make_server(state, port)
    threads = [threading.Thread(target=state.builder_loop, daemon=True, name="cgdsl-build"),
               threading.Thread(target=state.watcher_loop, daemon=True, name="cgdsl-watch")]
    for t in threads:
        t.start()
    if ready is not None:
        ready(server)
    try:
        server.serve_forever(poll_interval=0.2)
    finally:
        state.stop()
        server.server_close()
