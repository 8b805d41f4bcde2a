"""cgdsl.geometry.boolean_cost: booleans refused before manifold3d when they cannot fit."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from cgdsl.errors import BudgetError
from cgdsl.geometry import boolean_cost

ROOT = Path(__file__).resolve().parents[2]


def test_triangle_budget() -> None:
    boolean_cost.check_cost("union", [1000, 2000])
    with pytest.raises(BudgetError, match="would handle 2,000,001 triangles in all"):
        boolean_cost.check_cost("union", [2_000_000, 1])


def test_headroom_follows_the_address_space_limit() -> None:
    # in a child limited to 2 GiB: the headroom is below 2 GiB and above 0, and an
    # operation estimated at more than that is refused
    code = (
        "import resource; resource.setrlimit(resource.RLIMIT_AS, (2 << 30, 2 << 30))\n"
        "from cgdsl.geometry import boolean_cost as b\n"
        "room = b.memory_headroom(); assert 0 < room < 2 << 30, room\n"
        "n = (room - b.BASE_BYTES) // b.BYTES_PER_TRIANGLE + 1000\n"
        "b.MAX_BOOLEAN_TRIANGLES = 10**9\n"
        "try:\n    b.check_cost('union', [n])\nexcept Exception as e: print(type(e).__name__)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "BudgetError"
