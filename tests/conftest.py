"""Fixtures shared by the native and the Python tests."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
CORPUS = REPO / "tests" / "corpus"
SCENES = REPO / "scenes"


@pytest.fixture(scope="session")
def repo_root():
    return REPO


@pytest.fixture(scope="session")
def raytracer():
    """The native tracer as `make` builds it (`make test` builds it first)."""
    exe = REPO / "Raytracer"
    if not exe.exists():
        subprocess.run(["make", "-C", str(REPO), "Raytracer"], check=True)
    return exe


@pytest.fixture(scope="session")
def ceng2mi_cmd():
    """The installed console script, or the module run with this interpreter."""
    script = Path(sys.executable).parent / "ceng2mi"
    return [str(script)] if script.exists() else [sys.executable, "-m", "ceng2mi"]
