"""The lock file: it pins every dependency pyproject.toml names, inside pyproject's ranges,
and reproduce's check of it says whether this environment holds exactly those versions."""

from __future__ import annotations

import importlib.metadata
import os
import re
import tomllib

import numpy as np
import pytest
from packaging.requirements import Requirement
from tests_support import ROOT

from motionuq.commands.lockfile import check_lock, lock_line, matches, pins


def _requirements() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    names = list(project["dependencies"]) + list(project["optional-dependencies"]["test"])
    return [Requirement(text) for text in names]


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def test_the_lock_pins_every_dependency_inside_its_range():
    locked = pins((ROOT / "constraints.txt").read_text())
    for requirement in _requirements():
        name = _normal(requirement.name)
        assert name in locked, f"{name} is not pinned in constraints.txt"
        assert requirement.specifier.contains(locked[name], prereleases=True), (
            f"{name}=={locked[name]} is outside pyproject's {requirement.specifier}"
        )
    # The build backend the editable install is built with, inside its own range.
    build = tomllib.loads((ROOT / "pyproject.toml").read_text())["build-system"]["requires"]
    for text in build:
        requirement = Requirement(text)
        assert requirement.specifier.contains(locked[_normal(requirement.name)])


def test_the_oldest_constraints_are_the_floors_of_the_ranges():
    floors = pins((ROOT / "constraints-oldest.txt").read_text())
    for requirement in _requirements():
        (low,) = [spec.version for spec in requirement.specifier if spec.operator == ">="]
        pinned = floors[_normal(requirement.name)]
        # The pin is the floor's minor series, e.g. numpy>=1.26 -> numpy==1.26.*.
        major_minor = ([*low.split("."), "0"])[:2]
        assert pinned == ".".join(major_minor) + ".*", (requirement.name, pinned)


def test_the_check_names_each_pin_that_differs(tmp_path):
    numpy_version = importlib.metadata.version("numpy")
    major_minor = ".".join(numpy_version.split(".")[:2])
    lock = tmp_path / "lock.txt"
    lock.write_text(
        "# a comment\n"
        f"numpy=={numpy_version}\n"
        f"NumPy=={major_minor}.*\n"  # the same distribution, normalised; a glob
        "scipy==0.0.1\n"
        "not-a-distribution-motionuq==1.0\n"
        "setuptools==1.0\n"  # the build backend's pin: not in the environment, skipped
    )
    check = check_lock(lock)
    assert check.pins == 4  # numpy (its last line wins), scipy, the missing one, setuptools
    assert check.mismatches == (
        "not-a-distribution-motionuq: installed none, locked 1.0",
        f"scipy: installed {importlib.metadata.version('scipy')}, locked 0.0.1",
    )
    assert len(check.sha256) == 64
    assert "2 differ" in lock_line(check) and "scipy: installed" in lock_line(check)
    assert np.__version__ == numpy_version


def test_a_pin_matches_as_pip_reads_it():
    assert matches("2.1", "2.1.*") and matches("2.1.4", "2.1.*")
    assert not matches("2.10", "2.1.*") and not matches("2.2", "2.1.*")
    assert matches("6.0", "6.0.0") and matches("6.0.0", "6") and not matches("6.0.1", "6.0")
    assert matches("1.26.4", "1.26.4") and not matches("1.26.4", "1.26.5")
    assert matches("2.1rc1", "2.1.*") and matches("2.1.0+cpu", "2.1.0")


def test_a_missing_lock_file_is_a_mismatch(tmp_path):
    check = check_lock(tmp_path / "absent.txt")
    assert check.mismatches == ("the lock file does not exist",)
    assert "1 differ" in lock_line(check)


def test_no_lock_is_stated_as_such():
    assert "no lock file" in lock_line(check_lock(None))
    assert "no lock file" in lock_line(check_lock(""))


def test_the_environment_holds_the_lock_make_installed_it():
    """`make test` installs from $(LOCK) and names it in MOTIONUQ_LOCK: then every pin
    matches what is installed. Run outside make, or as `make LOCK= test`, there is no lock
    to hold."""
    lock = os.environ.get("MOTIONUQ_LOCK")
    if not lock:
        pytest.skip("not run by make with a lock file")
    check = check_lock(ROOT / lock)
    assert check.pins > 0
    assert not check.mismatches, lock_line(check)
