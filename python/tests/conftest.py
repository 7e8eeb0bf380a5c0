"""Where the repository and its binary are (the binary for comparisons with the command line)."""

import os
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture
def root() -> pathlib.Path:
    return ROOT


@pytest.fixture
def binary() -> pathlib.Path:
    path = pathlib.Path(os.environ.get("CUBLI_BIN", ROOT / "target" / "release" / "cubli"))
    if not path.exists():
        pytest.skip(f"no cubli binary at {path} (cargo build --release, or set CUBLI_BIN)")
    return path
