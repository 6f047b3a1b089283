"""The student-style tracers: skeleton/ with a patch each, built and scored (README.md here).

    python tests/student_tracers/students.py [NAME ...]     # builds them, prints the binaries

``build(name)`` copies skeleton/ (native/ as it was when the patches were written, frozen so that
the reference can change under them), applies ``NAME.patch`` and compiles it with the Makefile's
flags at -O1 into ``build/students/NAME/Raytracer``. Objects are cached by a hash of the unit's source,
every header of the patched copy and the flags, so the units a patch leaves alone are shared with
the other tracers, and nothing is rebuilt while neither the patch nor skeleton/ changes.
"""

import hashlib
import json
import re
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent
SKELETON = HERE / "skeleton"
BUILD = REPO / "build" / "students"


def names():
    """Every tracer, in name order."""
    return sorted(p.stem for p in HERE.glob("*.patch"))


def manifests():
    """{name: manifest} with each tracer's true mistakes (its NAME.json)."""
    return {n: json.loads((HERE / f"{n}.json").read_text()) for n in names()}


def _make_variable(name):
    """A ``NAME ?= value`` of the Makefile, split into words."""
    match = re.search(rf"^{name}\s*\?=\s*(.*)$", (REPO / "Makefile").read_text(), re.M)
    return match.group(1).split()


def _digest(*chunks):
    h = hashlib.sha256()
    for chunk in chunks:
        h.update(chunk if isinstance(chunk, bytes) else chunk.encode())
        h.update(b"\0")
    return h.hexdigest()[:16]


def _patched_copy(name, folder):
    """skeleton/ in ``folder`` with NAME.patch applied (a patch that does not apply raises)."""
    shutil.rmtree(folder, ignore_errors=True)
    shutil.copytree(SKELETON, folder)
    if not (HERE / f"{name}.patch").read_text().strip():  # the correct tracer
        return
    proc = subprocess.run(["patch", "-p1", "--batch", "--no-backup-if-mismatch", "-i",
                           str(HERE / f"{name}.patch")], cwd=folder, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{name}.patch does not apply to skeleton/:\n{proc.stdout}{proc.stderr}")


def build(name):
    """The tracer's binary, ``build/students/NAME/Raytracer`` (built when missing or stale)."""
    cxx = _make_variable("CXX")[0] if _make_variable("CXX") else "g++"
    # -O1, as a student's Makefile might: a third less compile than the Makefile's -O3, and the
    # same pixels (-ffp-contract=off stays)
    flags = ["-O1" if f.startswith("-O") else f for f in _make_variable("CXXFLAGS")]
    out = BUILD / name
    exe = out / "Raytracer"
    key = _digest((HERE / f"{name}.patch").read_bytes(), *(p.read_bytes() for p in sorted(SKELETON.glob("*.[ch]*"))),
                  cxx, *flags)
    stamp = out / "key"
    if exe.exists() and stamp.exists() and stamp.read_text() == key:
        return exe
    src = out / "src"
    _patched_copy(name, src)
    headers = [p.read_bytes() for p in sorted(src.glob("*.h"))]
    objects = []
    for unit in sorted(src.glob("*.cpp")):
        obj = BUILD / "obj" / f"{unit.stem}.{_digest(unit.read_bytes(), *headers, cxx, *flags)}.o"
        if not obj.exists():
            obj.parent.mkdir(parents=True, exist_ok=True)
            tmp = obj.with_suffix(f".{name}.tmp")
            _compile([cxx, *flags, "-c", str(unit), "-o", str(tmp)], name)
            tmp.replace(obj)  # whole objects only, also when two builds share one
        objects.append(str(obj))
    _compile([cxx, *flags, "-o", str(exe), *objects, *_make_variable("LDFLAGS")], name)
    stamp.write_text(key)
    return exe


def _compile(command, name):
    proc = subprocess.run(command, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{name}: {' '.join(command)} failed:\n{proc.stderr}")


def build_all(jobs=2):
    """{name: binary} for every tracer, ``jobs`` builds at a time."""
    with ThreadPoolExecutor(jobs) as pool:
        return dict(zip(names(), pool.map(build, names())))


def score(named, manifest):
    """How well ``named`` (rule ids and catalogue ids a diagnosis gave) matches a tracer's true
    mistakes: {"recall": found / true mistakes (1.0 for a correct tracer), "found": [the
    mistakes' ``what`` that were named], "missed": [...], "wrong": sorted wrong names}.

    A mistake is found when its rule or one of its accepted rules is named. A named rule is
    wrong when no mistake has it as rule or accepted rule; a named catalogue id is wrong when
    no mistake is exactly it."""
    from ceng2mi.diagnose.catalogue import CATALOGUE
    from ceng2mi.diagnose.rules import RULE_OF_MISTAKE, Rule

    rules = {Rule(n).value for n in named if n not in CATALOGUE}
    ids = {n for n in named if n in CATALOGUE}
    rules |= {RULE_OF_MISTAKE[i].value for i in ids}
    mistakes = manifest["mistakes"]
    found = [m for m in mistakes if rules & {m["rule"], *m["accept"]}]
    broken = {r for m in mistakes for r in (m["rule"], *m["accept"])}
    wrong = sorted(r for r in rules if r not in broken)
    wrong += sorted(i for i in ids if i not in {m["catalogue"] for m in mistakes})
    return {
        "recall": len(found) / len(mistakes) if mistakes else 1.0,
        "found": [m["what"] for m in found],
        "missed": [m["what"] for m in mistakes if m not in found],
        "wrong": wrong,
    }


if __name__ == "__main__":
    for n, exe in build_all().items():
        if not sys.argv[1:] or n in sys.argv[1:]:
            print(n, exe)
