"""Fixtures shared by the native and the Python tests."""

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
