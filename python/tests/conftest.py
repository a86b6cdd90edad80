"""Shared fixtures: the repository root and the built CLI binary, which the
tests compare the package against bit for bit."""

from __future__ import annotations

import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli() -> pathlib.Path:
    """`target/release/stickslip` of this repository, built if missing
    (`STICKSLIP_CLI` names another binary)."""
    given = os.environ.get("STICKSLIP_CLI")
    if given:
        return pathlib.Path(given)
    binary = ROOT / "target" / "release" / "stickslip"
    if not binary.exists():
        if shutil.which("cargo") is None:
            pytest.skip("no cargo to build the CLI the tests compare against")
        subprocess.run(
            ["cargo", "build", "--release", "--quiet"], cwd=ROOT, check=True
        )
    return binary


def run_cli(cli: pathlib.Path, *args: str) -> subprocess.CompletedProcess:
    """Runs the CLI, failing the test with its stderr when it fails."""
    p = subprocess.run([str(cli), *args], capture_output=True, text=True)
    assert p.returncode == 0, f"stickslip {' '.join(args)}: {p.stderr}"
    return p
