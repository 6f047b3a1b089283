"""Fixtures shared by the native and the Python tests."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
CORPUS = REPO / "tests" / "corpus"
SCENES = REPO / "scenes"
CHROMIUM = Path("/usr/bin/chromium")  # Debian's (make chromium), never a downloaded one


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


@pytest.fixture(scope="session")
def browser():
    """One headless Chromium for every page test of the run (Playwright drives it)."""
    if not CHROMIUM.exists():
        pytest.skip("no /usr/bin/chromium (make test installs it)")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        # root needs Chromium's own sandbox off
        b = p.chromium.launch(executable_path=str(CHROMIUM), headless=True,
                              args=["--no-sandbox"])
        yield b
        b.close()


@pytest.fixture(scope="session")
def graded_class(tmp_path_factory, ceng2mi_cmd):
    """The grade tests' class (tests/python/grade_class.py) graded once, straight through, on
    two workers: (submissions, scenes, gradebook, the grader's process)."""
    sys.path.insert(0, str(REPO / "tests" / "python"))
    import grade_class

    root = tmp_path_factory.mktemp("graded_class")
    submissions = grade_class.write_class(root / "submissions")
    scenes = grade_class.write_scenes(root / "scenes")
    out = root / "gradebook"
    proc = grade_class.grade(ceng2mi_cmd, submissions, scenes, out, "--workers", "2")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return submissions, scenes, out, proc


@pytest.fixture(scope="session")
def student_tracers():
    """The student-style tracers of tests/student_tracers/ (native/ with a patch each), built
    once (cached in build/students/): {name: binary}."""
    sys.path.insert(0, str(REPO / "tests" / "student_tracers"))
    import students

    return students.build_all(jobs=2)


# CENG2MI_TEST_PROFILE=FILE: per test, the Dr.Jit kernels it compiled (new files in the kernel
# cache) and its set-up/call/teardown seconds, written as JSON at the end (docs/testing.md).
_PROFILE = {}


def _kernel_cache_size():
    cache = Path(os.environ.get("DRJIT_CACHE_DIR", Path.home() / ".drjit"))
    return len(os.listdir(cache)) if cache.is_dir() else 0


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    if not os.environ.get("CENG2MI_TEST_PROFILE"):
        yield
        return
    before, start = _kernel_cache_size(), time.perf_counter()
    yield
    _PROFILE[item.nodeid] = {"kernels": _kernel_cache_size() - before,
                             "seconds": round(time.perf_counter() - start, 3)}


def pytest_sessionfinish(session):
    target = os.environ.get("CENG2MI_TEST_PROFILE")
    if target and _PROFILE:  # one file per xdist process: FILE.gw0, FILE.gw1, ...
        worker = os.environ.get("PYTEST_XDIST_WORKER")
        Path(f"{target}.{worker}" if worker else target).write_text(json.dumps(_PROFILE, indent=1))


# Under pytest-xdist (`make test` runs two processes, --dist loadgroup) a process takes a whole
# test file, so a file's module and session fixtures are built once. The grade files go to one
# process together: they share the graded class (~30 s to grade), and their sandboxed runs share
# one uid whose process limit a fork bomb in another file would exhaust.
def _xdist_group(path):
    if path.name.startswith(("test_grade", "test_gradescope")):
        return "grade"
    return str(path.relative_to(REPO))


@pytest.hookimpl(tryfirst=True)  # before xdist's own hook reads the groups into the node ids
def pytest_collection_modifyitems(config, items):
    for item in items:
        item.add_marker(pytest.mark.xdist_group(_xdist_group(item.path)))
