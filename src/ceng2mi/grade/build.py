"""Build one submission as the assignment does (``make`` in its folder) inside the sandbox,
and find the ``Raytracer`` it made.

The run of one (submission, scene) is ``compare.native_runner.run_native(build.exe, scene,
timeout_s, sandbox=sandbox)``: the tracer run exactly as ``compare`` runs it, sandboxed.
"""

import stat
from dataclasses import dataclass
from pathlib import Path

DEFAULT_BUILD_TIMEOUT_S = 5 * 60  # the assignment gives none; g++ -O3 of a tracer takes < 1 min
LOG_TAIL_CHARS = 16000
MAKEFILES = ("GNUmakefile", "makefile", "Makefile")  # the names make itself looks for


@dataclass
class Build:
    """What building one submission gave: ``exe``, or ``failure`` saying why there is none."""

    folder: Path
    exe: Path = None
    failure: str = None
    log: str = ""  # the end of make's output (stdout and stderr interleaved)
    wall_s: float = 0.0
    returncode: int = None
    limit: str = None

    @property
    def ok(self):
        return self.failure is None

    def to_dict(self):
        return {"exe": str(self.exe) if self.exe else None, "failure": self.failure,
                "log": self.log, "wall_s": self.wall_s, "returncode": self.returncode,
                "limit": self.limit}


def build_submission(folder, sandbox, *, timeout_s=DEFAULT_BUILD_TIMEOUT_S):
    """Run ``make`` in ``folder`` (the unpacked submission) inside ``sandbox``."""
    folder = Path(folder)
    build = Build(folder)
    if not any((folder / name).is_file() and not (folder / name).is_symlink()
               for name in MAKEFILES):
        build.failure = "no Makefile (the assignment builds the submission with make)"
        return build
    result = sandbox.run(["make"], folder, stderr_to_stdout=True, wall_s=timeout_s)
    build.wall_s, build.returncode, build.limit = result.wall_s, result.returncode, result.limit
    build.log = result.stdout[-LOG_TAIL_CHARS:].decode("utf-8", errors="replace")
    if result.limit == "wall time":
        build.failure = f"build timed out after {timeout_s:g} s (killed)"
    elif result.limit:
        build.failure = f"build stopped at the sandbox's {result.limit} limit"
    elif result.returncode != 0:
        build.failure = f"make failed ({result.describe()})"
    else:
        build.exe, build.failure = find_raytracer(folder)
    return build


def find_raytracer(folder):
    """(path, None) for ``folder/Raytracer`` when it is an executable regular file (a link is
    refused: it would bind some other file into the sandbox), else (None, reason)."""
    exe = Path(folder) / "Raytracer"
    try:
        info = exe.lstat()
    except FileNotFoundError:
        return None, "make succeeded but made no Raytracer in the submission's folder"
    if stat.S_ISLNK(info.st_mode):
        return None, "Raytracer is a link, not the program itself (refused)"
    if not stat.S_ISREG(info.st_mode) or not info.st_mode & 0o111:
        return None, "Raytracer is not an executable file"
    return exe, None
