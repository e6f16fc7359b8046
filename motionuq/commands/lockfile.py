"""The lock file a run was installed from (a pip constraints file, `constraints.txt`), and
whether this environment holds exactly its versions: what `make reproduce-paper` states at
the top of its summary."""

from __future__ import annotations

import hashlib
import importlib.metadata
import re
from dataclasses import dataclass
from pathlib import Path

from packaging.specifiers import InvalidSpecifier, SpecifierSet
from packaging.version import InvalidVersion

# Pins of the build backend's isolated environment: never installed in the venv itself.
BUILD_ONLY = frozenset({"setuptools"})
_PIN = re.compile(r"^\s*([A-Za-z0-9][A-Za-z0-9._-]*)\s*==\s*([^\s;#]+)")


@dataclass(frozen=True)
class LockCheck:
    """A lock file against the installed distributions. `path` None: installed from
    pyproject.toml's ranges, no lock. `mismatches`: one 'name: installed X, locked Y' each."""

    path: str | None
    sha256: str = ""
    pins: int = 0
    mismatches: tuple[str, ...] = ()


def _normal(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def pins(text: str) -> dict[str, str]:
    """The `name==version` lines of a constraints file (version may hold a `*`), by
    normalised name; comments, blank lines and other specifiers are skipped."""
    found = {}
    for line in text.splitlines():
        match = _PIN.match(line)
        if match:
            found[_normal(match.group(1))] = match.group(2)
    return found


def matches(installed: str, pinned: str) -> bool:
    """Whether version `installed` satisfies `==pinned` as pip reads it (PEP 440, by
    `packaging`): `2.1.*` takes 2.1, 2.1.4 and 2.1rc1, not 2.10; 6.0 == 6.0.0."""
    try:
        return SpecifierSet("==" + pinned).contains(installed, prereleases=True)
    except (InvalidSpecifier, InvalidVersion):
        return False


def check_lock(path: Path | None) -> LockCheck:
    """Compare every pin of the lock at `path` (None or '' for none) with the installed
    version (importlib.metadata), as `matches` reads a pin."""
    if path is None or str(path) == "":
        return LockCheck(path=None)
    if not Path(path).is_file():
        return LockCheck(path=str(path), mismatches=("the lock file does not exist",))
    data = Path(path).read_bytes()
    locked = pins(data.decode())
    mismatches = []
    for name, version in sorted(locked.items()):
        if name in BUILD_ONLY:
            continue
        try:
            installed = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            installed = "none"
        if not matches(installed, version):
            mismatches.append(f"{name}: installed {installed}, locked {version}")
    return LockCheck(
        path=str(path),
        sha256=hashlib.sha256(data).hexdigest(),
        pins=len(locked),
        mismatches=tuple(mismatches),
    )


def lock_line(check: LockCheck) -> str:
    """One markdown bullet: the lock, its hash and whether this environment matches it."""
    if check.path is None:
        return "- installed from pyproject.toml's version ranges (no lock file)"
    head = f"- installed from `{check.path}` (SHA-256 {check.sha256[:16]}…, {check.pins} pins)"
    if not check.mismatches:
        return head + ": every pin matches this environment"
    return (
        head
        + f": {len(check.mismatches)} differ from this environment ("
        + "; ".join(check.mismatches)
        + ")"
    )
