"""One scene's differing pixels explained with what the check-up found (issue 16, step 4).

The catalogue mistakes the check-up measured are rendered together by their native variant
(``build/mistakes/Raytracer-<ids>``): a differing pixel is explained where that image equals the
student's. Each mistake is credited with the explained pixels it changes on its own.
Findings without a catalogue id (a rule broken in a way no variant renders) are listed as what
may account for the rest. A tracer with nothing found costs one run of ``./Raytracer``.
"""

import time
from pathlib import Path

import numpy as np

from ... import REPO
from ...compare.native_runner import run_native
from ...scene.errors import UserError
from ..diagnosis import Diagnosis, Finding
from ..variants import native_variant
from .run import run_checkup

_CHECKUPS = {}  # (exe, size, mtime) -> Checkup: one check-up per tracer per process


def checkup_for(exe, tracer, progress=None):
    """The cached Checkup of the tracer at exe (run once per process and binary)."""
    exe = Path(exe)
    stat = exe.stat()
    key = (str(exe.resolve()), stat.st_size, stat.st_mtime_ns)
    if key not in _CHECKUPS:
        _CHECKUPS[key] = run_checkup(tracer, progress=progress)
    return _CHECKUPS[key]


def _render(ids, scene, native_root):
    exe = native_variant(native_root, ids) if ids else Path(native_root) / "Raytracer"
    run = run_native(exe, scene)
    if not run.ok:
        raise UserError(f"{scene}: {exe.name} {run.failure}")
    return run.image


def diagnose_scene(scene, student, checkup, *, native_root=REPO):
    """Diagnosis of one scene's student image, with checkup's findings."""
    t0 = time.perf_counter()
    student = np.asarray(student)
    correct = _render(frozenset(), scene, native_root)
    pixels = correct.shape[0] * correct.shape[1]
    d = Diagnosis(str(scene), pixels, pixels, correct=correct, student=student,
                  checkup=[f for f in checkup.findings if f.trusted])
    if correct.shape != student.shape:
        h, w = student.shape[:2]
        d.note = f"the image is {w} x {h}, the scene's is {correct.shape[1]} x {correct.shape[0]}"
        d.unexplained = pixels
        return d
    differs = (correct != student).any(axis=2)
    d.differing = int(differs.sum())
    ids = frozenset(checkup.mistakes) | frozenset(checkup.camera_ids)
    if not d.differing or not ids:
        d.unexplained = d.differing
        d.seconds = time.perf_counter() - t0
        return d
    try:
        full = _render(ids, scene, native_root)
    except UserError:  # a set native/ refuses to build together: each one alone
        full = None
    everything = (full == student).all(axis=2) & differs if full is not None \
        else np.zeros_like(differs)
    for m in sorted(ids):
        # credited with the explained pixels it changes alone (one build per tracer: the set;
        # the single variants are shared by every tracer)
        alone = _render(frozenset({m}), scene, native_root)
        own = (everything & (alone != correct).any(axis=2)) if len(ids) > 1 or full is None \
            else everything
        if full is None:
            own = (alone == student).all(axis=2) & differs
        if own.sum():
            d.findings.append(Finding(m, int(own.sum()), float(own.sum()) / d.differing))
            d.explained_masks[m] = own
            everything = everything | own
    d.findings.sort(key=lambda f: (-f.pixels, f.id))
    d.unexplained = d.differing - int(everything.sum())
    d.seconds = time.perf_counter() - t0
    return d
