"""The content-addressed build cache of sweeps (cgdsl.batch.cache).

The key of a job is the SHA-256 of a canonical JSON document holding the hash of every
shipped file (script, imports, meshes) with its path, the labels messages use, the
parameter texts, the step budget, and the versions of cgdsl, Python and the geometry
libraries. An entry is a folder ``<dir>/<key[:2]>/<key>/`` holding the exported files
and ``entry.json`` (their SHA-256 hashes and the variant's report). Entries are written
into a temporary folder and renamed into place, so a reader never sees half an entry; a
hit is checked against the stored hashes (a damaged entry is a miss and is rebuilt).
Only successful builds are stored.

Imports only the standard library and :mod:`cgdsl.batch.jobs`.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cgdsl.batch.jobs import Job

__all__ = ["job_key", "Cache", "CacheEntry"]

_FORMAT = 1


def job_key(job: Job) -> str:
    """The cache key of ``job`` (its name and key fields are not part of it)."""
    doc = {
        "format": _FORMAT,
        "script": job.script,
        "files": {rel: hashlib.sha256(data).hexdigest() for rel, data in job.files.items()},
        "labels": job.labels,
        "params": job.params,
        "max_steps": job.max_steps,
        "versions": job.versions,
    }
    text = json.dumps(doc, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


@dataclass(frozen=True)
class CacheEntry:
    """A stored build: the exported files' bytes and the report of the build."""

    files: dict[str, bytes]
    report: dict[str, Any]


class Cache:
    """A cache folder (created on first store)."""

    def __init__(self, root: Path):
        self.root = Path(root)

    def _folder(self, key: str) -> Path:
        return self.root / key[:2] / key

    def load(self, key: str) -> CacheEntry | None:
        """The entry stored under ``key``, or None (missing or damaged)."""
        folder = self._folder(key)
        try:
            meta = json.loads((folder / "entry.json").read_text(encoding="utf-8"))
            files: dict[str, bytes] = {}
            for name, digest in meta["files"].items():
                data = (folder / "files" / name).read_bytes()
                if hashlib.sha256(data).hexdigest() != digest:
                    return None
                files[name] = data
            return CacheEntry(files, dict(meta["report"]))
        except (OSError, ValueError, KeyError, TypeError):
            return None

    def store(self, key: str, files: dict[str, bytes], report: dict[str, Any]) -> None:
        """Store a successful build under ``key`` (an OSError is left to the caller)."""
        folder = self._folder(key)
        folder.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=".tmp-", dir=folder.parent))
        try:
            for name, data in files.items():
                target = tmp / "files" / name
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_bytes(data)
            meta = {"format": _FORMAT, "key": key, "report": report,
                    "files": {n: hashlib.sha256(d).hexdigest() for n, d in files.items()}}
            (tmp / "entry.json").write_text(json.dumps(meta, indent=1, sort_keys=True),
                                            encoding="utf-8")
            if folder.exists():
                # a damaged entry (load said no): replace it
                old = Path(tempfile.mkdtemp(prefix=".old-", dir=folder.parent))
                os.replace(folder, old / "entry")
                shutil.rmtree(old, ignore_errors=True)
            os.replace(tmp, folder)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
