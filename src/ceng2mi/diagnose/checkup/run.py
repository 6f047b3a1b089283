"""The check-up run: every family's probes through the student's tracer and ours, then the
fits in order (camera first: later families compare pixel for pixel with ours rendered with the
camera mistakes found), findings out.

    checkup = run_checkup(tracer)            # tracer(path) -> native_runner.NativeRun
    for f in checkup.findings: print(f.rule.value, f.mistake, f.sentence)

Ours is the native reference ``./Raytracer`` (and ``build/mistakes/Raytracer-<ids>`` for a
camera mistake or a hypothesis a fit tests), milliseconds per probe.
"""

import tempfile
import time
from pathlib import Path

import numpy as np

from ... import REPO
from ...compare.native_runner import run_native
from ...scene.errors import UserError
from . import families as F
from . import fits, lights, shadows, shapes
from ..rules import Rule
from .finding import Checkup, Finding

# (family, its probes, its fit) in the order the fits run: each may read what those before it
# measured (ctx.facts).
FAMILIES = (
    ("camera", F.camera, fits.fit_camera),
    ("nearest", F.nearest, shapes.fit_nearest),
    ("cracks", F.cracks, shadows.fit_cracks),
    ("backfaces", F.backfaces, shapes.fit_backfaces),
    ("ambient", F.ambient, fits.fit_ambient),
    ("diffuse", F.diffuse, fits.fit_diffuse),
    ("shadows", F.shadows, shadows.fit_shadows),
    ("specular", F.specular, lights.fit_specular),
    ("mirrors", F.mirrors, lights.fit_mirrors),
    ("offsets", F.offsets, shadows.fit_offsets),
    ("output", F.output, shapes.fit_output),
    ("precision", F.precision, shapes.fit_precision),
    ("inputs", F.inputs, shapes.fit_inputs),
)

# Families that read levels, not positions: measured even where the camera is not understood.
POSITION_FREE = {"camera", "ambient", "diffuse", "mirrors", "inputs"}

# Found by the nearest and back-face families, these change every ray of a later probe: later
# families compare with ours rendered with them.
HIT_IDS = {"hits-behind-origin", "nearest-not-taken", "backface-culling"}


def all_probes():
    """{family: {probe name: Probe}}."""
    return {family: make() for family, make, _ in FAMILIES}


class Context:
    def __init__(self, folder, student_images, probes, native_root=REPO, tracer=None, bases=None):
        self.folder, self.native_root = Path(folder), native_root
        self.tracer, self.bases = tracer, bases or {}  # bases: probes read in the sample layout
        self.images, self.probes = student_images, probes
        self.facts = {}
        self.skipped = {}
        self._ours = {}
        self.ours_seconds = 0.0

    def student(self, name):
        image = self.images.get(name)
        if image is None:
            raise _NoImage(name)
        return image

    def skip(self, family, why):
        self.skipped[family] = why

    def _render(self, path, ids):
        from ..variants import native_variant

        t0 = time.perf_counter()
        exe = native_variant(self.native_root, ids) if ids else self.native_root / "Raytracer"
        run = run_native(exe, path)
        self.ours_seconds += time.perf_counter() - t0
        if not run.ok:
            raise UserError(f"{path}: {exe.name} {run.failure}")
        return run.image

    def variant(self, name, ids):
        """Ours with these catalogue ids, and the camera's found so far."""
        camera = self.facts.get("camera_ids") or frozenset()
        geometric = frozenset(ids) | self.reference_ids
        key = (name, geometric)
        if key not in self._ours:
            path = self.folder / f"{name}.txt"
            if name in self.bases:  # the student's image is of the sample layout: so is ours
                path = self.folder / f"{name}.sample-layout.txt"
                path.write_text(self.bases[name])
            self._ours[key] = self._render(path, geometric)
        return fits._index_ops(self._ours[key], "image-flipped" in camera,
                               "image-mirrored" in camera)

    @property
    def reference_ids(self):
        """The mistakes found so far that every later probe's ours is rendered with: the
        camera's (pixel for pixel) and which hit wins (every ray a later probe casts)."""
        camera = self.facts.get("camera_ids") or frozenset()
        return (camera & set(fits.GEOMETRIC_CAMERA)) | self.facts.get("hit_ids", frozenset())

    def ours(self, name):
        return self.variant(name, ())

    def ours_of(self, probe):
        path = self.folder / f"aux-{len(self._ours)}.txt"
        path.write_text(probe.text())
        camera = self.facts.get("camera_ids") or frozenset()
        image = self._render(path, self.reference_ids)
        return fits._index_ops(image, "image-flipped" in camera, "image-mirrored" in camera)


class _NoImage(Exception):
    pass


def run_checkup(tracer, *, progress=None, native_root=REPO):
    """The Checkup of a tracer (a callable running it on a scene path)."""
    from ..inputs import student_image

    progress = progress or (lambda line: None)
    probes = all_probes()
    result = Checkup()
    with tempfile.TemporaryDirectory(prefix="ceng2mi-checkup-") as folder:
        folder = Path(folder)
        images, failures, bases, written = {}, {}, {}, set()
        unclamped = None  # (probe, imageio.PpmFile) of the first file with values out of range
        t0 = time.perf_counter()
        named = {n: p for family in probes.values() for n, p in family.items()}
        for i, (name, probe) in enumerate(named.items(), 1):
            path = folder / f"{name}.txt"
            path.write_text(probe.text())
            progress(f"check-up [{i}/{len(named)}] {name}")
            run, base = student_image(tracer, path)
            if run.ok:
                images[name] = run.image
                written.add(run.output_name)
                if run.ppm is not None and run.ppm.out_of_range and unclamped is None:
                    unclamped = (name, run.ppm)
                if base is not None:
                    bases[name] = base
            else:
                failures[name] = run.failure
        student_s = time.perf_counter() - t0
        ctx = Context(folder, images, named, native_root, tracer, bases)
        t0 = time.perf_counter()
        for family, _, fit in FAMILIES:
            unplaced = "camera_ids" in ctx.facts and ctx.facts["camera_ids"] is None
            if family not in POSITION_FREE and unplaced:
                ctx.skip(family, "your markers land where no camera model puts them: fix the "
                                 "camera first (this probe compares pixel for pixel)")
                continue
            try:
                if any(ctx.images.get(n) is not None and
                       ctx.images[n].shape != ctx.ours(n).shape for n in probes[family]):
                    ctx.skip(family, "your image has another size than the probe's")
                    continue
                found = fit(ctx)
                result.findings += found
                if family == "nearest" and found:
                    ctx.facts["nearest_found"] = True
                if family in ("nearest", "cracks", "backfaces"):
                    hits = {f.mistake for f in found if f.mistake in HIT_IDS}
                    ctx.facts["hit_ids"] = ctx.facts.get("hit_ids", frozenset()) | hits
            except _NoImage as e:
                ctx.skip(family, f"your tracer gave no image of {e.args[0]}: "
                                 f"{failures.get(e.args[0], 'no image')}")
        # the input family's rewrites are the student's runs too
        inputs_s = getattr(ctx, "inputs_seconds", 0.0)
        result.seconds["student"] = student_s + inputs_s
        if unclamped is not None:  # the image as read is clamped: the fits measure the rest
            name, ppm = unclamped
            result.findings.append(Finding(
                Rule.OUTPUT, f"{ppm.clamp_finding}: clamp each channel to 0..255 before "
                "writing", {"largest": ppm.largest, "smallest": ppm.smallest,
                            "over_maxval": ppm.over_maxval}, name))
        if written - {"output.ppm"}:
            result.findings.append(Finding(
                Rule.OUTPUT, f"your tracer writes {', '.join(sorted(written - {'output.ppm'}))}, "
                "not output.ppm in the folder it runs in", {"files": sorted(written)},
                next(iter(images))))
        result.seconds["ours"] = ctx.ours_seconds
        result.seconds["fits"] = time.perf_counter() - t0 - ctx.ours_seconds - inputs_s
        result.skipped = ctx.skipped
        result.camera_ids = ctx.facts.get("camera_ids") or frozenset()
        for f in result.findings:
            if f.probe in images:
                result.images[f.probe] = (images[f.probe], ctx.ours(f.probe))
    return result


def write_pictures(folder, checkup):
    """One PNG per finding: the probe's name, your image, ours, where they differ."""
    from ...compare.image_diff import write_panels

    files = []
    for i, f in enumerate(checkup.findings, 1):
        if f.probe not in checkup.images:
            continue
        student, ours = checkup.images[f.probe]
        differs = (student != ours).any(axis=2)
        name = f"checkup-{i:02d}-{f.rule.value}.png"
        write_panels(Path(folder) / name, [
            (f"probe {f.probe}: your tracer", student), ("ours (RULES.md)", ours),
            ("pixels that differ", np.repeat(differs[..., None] * 255, 3, axis=2).astype(np.uint8)),
        ], title=f"{f.rule.title}: {f.mistake or 'measured'}")
        files.append(name)
        f.measured = {**f.measured, "picture": name}
    return files
