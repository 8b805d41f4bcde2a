"""Atomic writes: a failed write leaves neither a partial target nor a temporary file,
and replaces nothing; finished files get the usual permissions."""

from __future__ import annotations

import os
import stat

import pytest

from cgdsl.errors import ExportError
from cgdsl.geometry.files import atomic_write_bytes, atomic_writer


def test_success_writes_with_umask_permissions(tmp_path):
    target = tmp_path / "sub" / "a.bin"
    atomic_write_bytes(target, b"abc")
    assert target.read_bytes() == b"abc"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    assert [p.name for p in target.parent.iterdir()] == ["a.bin"]


def test_failure_keeps_the_old_file_and_cleans_up(tmp_path):
    target = tmp_path / "a.bin"
    target.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_writer(target) as f:
            f.write(b"half")
            raise RuntimeError("interrupted")
    assert target.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["a.bin"]


def test_unwritable_folder_is_an_export_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ExportError, match="cannot write"):
        atomic_write_bytes(blocker / "a.bin", b"abc")
