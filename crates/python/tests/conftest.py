"""Shared fixtures: the repository root, the CLI binary to compare against, the CI flag."""

import os
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[3]


def cli_binary() -> Path:
    """The `spacemanip` binary: $SPACEMANIP_BIN, else the release build of the workspace
    (built here if absent)."""
    env = os.environ.get("SPACEMANIP_BIN")
    if env:
        return Path(env)
    target = Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
    exe = target / "release" / "spacemanip"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "--bin", "spacemanip"], cwd=REPO,
                       check=True)
    return exe


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def cli() -> Path:
    return cli_binary()


def in_ci() -> bool:
    return os.environ.get("CI", "").lower() in ("1", "true", "yes")


def need_tool(name: str) -> str:
    """The path of `name`; skipped with a message outside CI, a failure under CI=true."""
    path = shutil.which(name)
    if path is None:
        message = f"`{name}` is not installed (Debian: apt-get install {name})"
        if in_ci():
            pytest.fail(message + "; CI must install it")
        pytest.skip(message)
    return path
