"""cgdsl.inputs: only regular files are read, with a size bound, errors naming the file."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from cgdsl.errors import BudgetError, ImportFailed
from cgdsl.inputs import read_regular_bytes


def test_reads_a_regular_file(tmp_path: Path) -> None:
    f = tmp_path / "a.cg"
    f.write_bytes(b"x = 1;\n")
    assert read_regular_bytes(f) == b"x = 1;\n"


def test_refuses_fifo_device_folder_loop_and_long_names(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo.cg"
    os.mkfifo(fifo)  # opening it for reading would block for ever
    loop = tmp_path / "loop.cg"
    loop.symlink_to(loop)
    cases = {fifo: "not a regular file", Path("/dev/zero"): "not a regular file",
             tmp_path: "is a folder", loop: "cannot read",
             tmp_path / ("a" * 300): "cannot read", tmp_path / "missing.cg": "no such file"}
    for path, words in cases.items():
        with pytest.raises(ImportFailed, match=words) as info:
            read_regular_bytes(path)
        assert str(path)[:50] in info.value.message


def test_size_bound(tmp_path: Path) -> None:
    f = tmp_path / "big.obj"
    f.write_bytes(b"x" * 1000)
    with pytest.raises(BudgetError, match="1,000 bytes is more than the 999"):
        read_regular_bytes(f, max_bytes=999)
    assert len(read_regular_bytes(f, max_bytes=1000)) == 1000
