"""Helpers of the native tests: running the tracer binaries and reading their images.

(Kept out of conftest.py so that test modules can import them by a name no other conftest shares.)
"""

import os
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]

SANITIZER_ENV = {
    "ASAN_OPTIONS": "halt_on_error=1:abort_on_error=0:detect_leaks=1",
    "UBSAN_OPTIONS": "halt_on_error=1:print_stacktrace=1",
}
_LSAN_BROKEN = "LeakSanitizer has encountered a fatal error"


def sanitizer_env(exe):
    """The environment for a sanitized run. LeakSanitizer needs ptrace; where it cannot run (some
    containers) it says so and fails every process, so leak checking is then left out."""
    env = dict(os.environ, **SANITIZER_ENV)
    probe = subprocess.run([str(exe), "--help"], env=env, capture_output=True, text=True)
    if _LSAN_BROKEN in probe.stderr:
        env["ASAN_OPTIONS"] = env["ASAN_OPTIONS"].replace("detect_leaks=1", "detect_leaks=0")
    return env


@dataclass
class Result:
    returncode: int
    stdout: str
    stderr: str


@dataclass
class Native:
    """One tracer binary."""
    name: str
    exe: Path
    sanitized: bool

    def __post_init__(self):
        self.env = sanitizer_env(self.exe) if self.sanitized else None

    def run(self, *args, cwd=None, check=False, timeout=300):
        env = self.env if self.sanitized else None
        proc = subprocess.run([str(self.exe), *map(str, args)], cwd=cwd, env=env, capture_output=True,
                              text=True, timeout=timeout)
        if self.sanitized:
            for marker in ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:"):
                assert marker not in proc.stderr, f"{self.name}: sanitizer report\n{proc.stderr}"
        if check:
            assert proc.returncode == 0, f"{self.name} {args} failed ({proc.returncode}):\n{proc.stderr}"
        return Result(proc.returncode, proc.stdout, proc.stderr)

    def render(self, scene, out_dir, *options):
        """Render ``scene`` to a PPM in ``out_dir`` and return it as an HxWx3 uint8 array."""
        out = Path(out_dir) / (Path(scene).stem + f".{self.name}.ppm")
        self.run("-q", "-o", out, *options, scene, check=True)
        return read_ppm(out)


def read_ppm(path):
    """The binary PPM the tracer writes (P6, maxval 255, no comments), as HxWx3 uint8."""
    data = Path(path).read_bytes()
    fields, pos = [], 0
    while len(fields) < 4:  # magic, width, height, maxval; then exactly one whitespace byte
        while data[pos:pos + 1].isspace():
            pos += 1
        end = pos
        while not data[end:end + 1].isspace():
            end += 1
        fields.append(data[pos:end])
        pos = end
    assert fields[0] == b"P6" and fields[3] == b"255", data[:20]
    w, h = int(fields[1]), int(fields[2])
    pixels = data[pos + 1:]
    assert len(pixels) == w * h * 3, (len(pixels), w, h)
    return np.frombuffer(pixels, dtype=np.uint8).reshape(h, w, 3)


def build(target):
    """The path of a Makefile target, built first if it is not there."""
    exe = REPO / target
    if not exe.exists():
        subprocess.run(["make", "-C", str(REPO), target], check=True, capture_output=True)
    return exe


def mistake_variant(*ids):
    """The tracer with the given mistake switches turned on (build/mistakes/Raytracer-<ids>,
    native/README.md), brought up to date by make."""
    name = "+".join(sorted(ids))
    target = f"build/mistakes/Raytracer-{name}"
    proc = subprocess.run(["make", "-s", "-C", str(REPO), target], capture_output=True, text=True)
    assert proc.returncode == 0, f"make {target} failed:\n{proc.stderr}"
    return Native(name, REPO / target, sanitized=False)
