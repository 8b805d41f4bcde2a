"""The package metadata agrees with itself: every version requirements.lock pins (what
`make test` and `make demo` run) lies inside the tested range pyproject.toml declares, and
the license file is the one the metadata names."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

packaging = pytest.importorskip("packaging.requirements")
from packaging.requirements import Requirement  # noqa: E402
from packaging.utils import canonicalize_name  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _project() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]


def _lock() -> dict[str, str]:
    pins = {}
    for line in (ROOT / "requirements.lock").read_text().split():
        name, _, version = line.partition("==")
        pins[canonicalize_name(name)] = version
    return pins


def test_every_locked_version_is_inside_its_declared_range():
    project = _project()
    lock = _lock()
    requirements = list(project["dependencies"])
    for extra in ("cadquery", "dev"):  # [step]'s OCP wheel is not the lock's (see README)
        requirements += project["optional-dependencies"][extra]
    checked = 0
    for text in requirements:
        req = Requirement(text)
        # every declared range has both bounds
        ops = {spec.operator for spec in req.specifier}
        assert ">=" in ops and "<" in ops or req.name == "ruff", text
        pinned = lock.get(canonicalize_name(req.name))
        assert pinned is not None, f"{req.name} is not in requirements.lock"
        assert req.specifier.contains(pinned, prereleases=True), (text, pinned)
        checked += 1
    assert checked == len(requirements) >= 10


def test_core_dependencies_hold_no_test_tools():
    core = {canonicalize_name(Requirement(r).name) for r in _project()["dependencies"]}
    assert not core & {"lib3mf", "pytest", "ruff"}


def test_the_license_file_is_mit_as_the_metadata_says():
    project = _project()
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "WITHOUT WARRANTY OF ANY KIND" in text
