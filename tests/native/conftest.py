"""Fixtures of the native tests: the tracer binaries.

`native` is parametrized over the release build (./Raytracer) and the AddressSanitizer +
UndefinedBehaviorSanitizer build (build/Raytracer-asan), so every test that takes it runs
under both; the sanitizer run fails on any report.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))          # native_tools
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))      # reference_tracer

from native_tools import Native, build  # noqa: E402


@pytest.fixture(scope="session")
def release():
    return Native("release", build("Raytracer"), sanitized=False)


@pytest.fixture(scope="session")
def asan():
    return Native("asan", build("build/Raytracer-asan"), sanitized=True)


@pytest.fixture(scope="session", params=["release", "asan"])
def native(request):
    """Both builds, one after the other."""
    return request.getfixturevalue(request.param)
