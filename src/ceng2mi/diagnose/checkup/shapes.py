"""The check-up's measurements of hits, faces, output values and precision (see fits.py for
``ctx``)."""

import numpy as np

from ..rules import Rule
from . import families as F
from .finding import Finding
from .fits import _f, _index_ops


def _nearer(student, a, b, region):
    """Share of region where the student's pixel is nearer a than b (L1 over channels)."""
    s, a, b = (x[region].astype(float) for x in (student, a, b))
    return float(np.mean(np.abs(s - a).sum(axis=1) < np.abs(s - b).sum(axis=1)))


def _gain(student, ours, mask):
    s, o = student[mask].astype(float), ours[mask].astype(float)
    keep = o > 8
    return float(np.median(s[keep] / o[keep])) if keep.any() else 1.0


def fit_nearest(ctx):
    out = []
    far_first = {}
    for name in ("nearest-sphere-first", "nearest-triangle-first", "nearest-mesh-faces"):
        probe = ctx.probes[name]
        student, ours = ctx.student(name), ctx.ours(name)
        if name == "nearest-mesh-faces":
            alone = F.Probe(**{**probe.__dict__})
            kind, m, faces = probe.shapes[0]
            alone.shapes = [(kind, m, faces[:2])]
        else:
            alone = F.without_last_shape(probe)
        far = ctx.ours_of(alone)
        region = (far != ours).any(axis=2) & (far.max(axis=2) > 20)
        if region.sum() < 5:
            continue
        g = _gain(student[..., 1], ours[..., 1], ~region & (ours[..., 1] > 8))
        far_first[name] = _nearer(student, g * far, g * ours, region) if name.endswith("faces") \
            else _nearer(student, far, ours, region)
    measured = {k: _f(v) for k, v in far_first.items()}
    objects = [far_first.get(n, 0) for n in ("nearest-sphere-first", "nearest-triangle-first")]
    if min(objects) > 0.8:
        out.append(Finding(Rule.NEAREST_HIT, "where two objects overlap your image shows the "
                           "one first in the file, not the nearest: keep the smallest t > 0 "
                           "over all objects", measured, "nearest-sphere-first",
                           mistake="nearest-not-taken"))
    elif max(objects) > 0.8:
        which = "a sphere" if objects[0] > 0.8 else "a triangle"
        out.append(Finding(Rule.NEAREST_HIT, f"where {which} first in the file lies behind "
                           "another object, your image shows it: keep the nearest hit",
                           measured, "nearest-sphere-first" if objects[0] > .8
                           else "nearest-triangle-first"))
    elif far_first.get("nearest-mesh-faces", 0) > 0.8:
        out.append(Finding(Rule.NEAREST_HIT, "within a mesh your image shows the first face "
                           "hit, not the nearest: keep the smallest t over every face",
                           measured, "nearest-mesh-faces"))
    name = "nearest-tie-file-order"
    student, ours = ctx.student(name), ctx.ours(name)
    region = ours.max(axis=2) > 10
    if region.sum() >= 5:
        later = ours[..., [1, 0, 2]]  # the green triangle in place of the red mesh face
        share = _nearer(student, later, ours, region)
        if share > 0.8:
            out.append(Finding(Rule.NEAREST_HIT, "a triangle and a mesh face on the same "
                               "vertices: yours shows the triangle, later in the file; equally "
                               "near hits go to the one first in the file (not by type)",
                               {"later_share": _f(share)}, name))
    name = "nearest-behind-camera"
    student, ours = ctx.student(name), ctx.ours(name)
    behind = ctx.variant(name, ("hits-behind-origin",))
    region = (behind != ours).any(axis=2)
    if region.sum() >= 5:
        share = _nearer(student, behind, ours, region)
        if share > 0.8:
            out.append(Finding(Rule.NEAREST_HIT, "a sphere behind the camera shows in your "
                               "image: reject hits with t <= 0", {"share": _f(share)}, name,
                               mistake="hits-behind-origin"))
    return out


def fit_backfaces(ctx):
    name = "backface"
    student = ctx.student(name).astype(float)
    h, w, _ = student.shape
    centre = np.median(student[h // 3:2 * h // 3, w // 3:2 * w // 3].reshape(-1, 3), axis=0)
    r, g, b = centre
    measured = {"centre": [float(x) for x in centre]}
    if np.abs(centre - 40).max() <= 1:
        return [Finding(Rule.TRIANGLE_NORMAL, "a triangle seen from its back is not drawn "
                        "(the grey background shows): accept hits from both sides",
                        measured, name, mistake="backface-culling")]
    if g > 3 and b < 2:
        return [Finding(Rule.TRIANGLE_NORMAL, "a triangle seen from its back is lit by the "
                        "light on the camera's side, not by the one its normal faces: keep "
                        "the file-order normal, do not flip it toward the viewer", measured,
                        name, mistake="two-sided-lighting")]
    if g > 3 and b > 3:
        return [Finding(Rule.TRIANGLE_NORMAL, "a triangle seen from its back is lit from both "
                        "sides: n = normalize(cross(v2 - v1, v3 - v1)) and max(0, n.l)",
                        measured, name)]
    return []


def fit_output(ctx):
    """The ramps made of the ambient term where it is right, else of the diffuse term."""
    factor = ctx.facts.get("ambient_factor")
    if factor is not None and abs(factor - 1) <= 0.01:
        suffix = ""
    elif ctx.facts.get("diffuse_ok"):
        suffix = "-diffuse"
    else:
        ctx.skip("output", "neither the ambient nor the diffuse term the ramps are made of is "
                           "right yet")
        return []
    ids = ctx.facts.get("camera_ids") or frozenset()
    out = []
    for ramp, values in F.RAMPS.items():
        name = ramp + suffix
        img = _index_ops(ctx.student(name), "image-flipped" in ids,
                         "image-mirrored" in ids).astype(int)
        got = [int(np.median(img[4:12, 8 * i + 2:8 * i + 6])) for i in range(len(values))]
        want = [min(int(np.floor(v)), 255) for v in values]
        if got == want:
            continue
        measured = {"values": list(values), "yours": got, "expected": want}
        if ramp == "output-fractions":
            # (the diffuse ramp's values sit a hair below v: x.5 may round either way)
            rounded = all(g == np.floor(v + 0.5) or (v % 1 == 0.5 and g == np.floor(v))
                          for g, v in zip(got, values))
            if rounded and got != want:
                out.append(Finding(Rule.OUTPUT, "your values are rounded (100.75 -> 101, 50.5 "
                                   "-> 51); truncate: floor(c)", measured, name,
                                   mistake="round-not-truncate"))
            else:
                offs = [g - v for g, v in zip(got, values)]
                out.append(Finding(Rule.OUTPUT, f"known values come out {_f(min(offs))} to "
                                   f"{_f(max(offs))} from themselves: write floor(min(max(c, "
                                   "0), 255))", measured, name))
        else:
            wrapped = [int(np.floor(v)) % 256 for v in values]
            if got == wrapped:
                out.append(Finding(Rule.OUTPUT, "values above 255 wrap around (300.25 -> 44): "
                                   "clamp to 255 before the cast", measured, name,
                                   mistake="no-clamp"))
            elif len(set(got)) == 1:
                out.append(Finding(Rule.OUTPUT, f"values above 255 come out as {got[0]}: "
                                   "clamp at 255", measured, name))
            else:
                out.append(Finding(Rule.OUTPUT, "values above 255 come out as "
                                   f"{', '.join(map(str, got))}: clamp at 255", measured, name))
    return out


def _moved_pixels(ctx, pairs, found=()):
    """(pixels more than 2 levels apart between each near and far image: the student's, ours,
    all pixels) over the (near, far) probe pairs."""
    theirs = ours = pixels = 0
    for near, far in pairs:
        a, b = ctx.student(near), ctx.student(far)
        oa, ob = ctx.variant(near, found), ctx.variant(far, found)
        theirs += int((np.abs(a.astype(int) - b).max(axis=2) > 2).sum())
        ours += int((np.abs(oa.astype(int) - ob).max(axis=2) > 2).sum())
        pixels += a.shape[0] * a.shape[1]
    return theirs, ours, pixels


def fit_precision(ctx):
    if not ctx.facts.get("camera_known"):
        ctx.skip("precision", "the camera is not understood (moving the scene moves the rays)")
        return []
    distance = f"{int(np.linalg.norm(F.FAR)):,}"
    found = tuple(ctx.facts.get("shadow_ids", ()))  # acne of a missing offset moves too
    unlit = _moved_pixels(ctx, [(f"{n}-unlit", f"{n}-unlit-far") for n in F.UNLIT_PROBES], found)
    if unlit[0] > unlit[1] + 5:
        return [Finding(Rule.PRECISION, f"{unlit[0]} of {unlit[2]} pixels of two unlit probes "
                        f"change (ours: {unlit[1]}) when they move {distance} from the origin: "
                        "hits and silhouettes move, compute in double",
                        {"changed": unlit[0], "ours_changed": unlit[1]},
                        f"{F.UNLIT_PROBES[0]}-unlit-far")]
    # (an ambient term that is not constant may come from a point at the file's origin: it
    # would move with the scene; only the probes without ambient light are moved then)
    keep = [n for n in F.FAR_PROBES if ctx.facts.get("ambient_factor") is not None
            or not any(ctx.probes[n].ambient)]
    lit = _moved_pixels(ctx, [(n, f"{n}-far") for n in keep], found)
    if lit[0] > lit[1] + max(5, 0.005 * lit[2]):
        return [Finding(Rule.SHADOWS, f"{lit[0]} of {lit[2]} lit pixels change (ours: {lit[1]}) "
                        f"when {len(keep)} probe(s) move {distance} from the origin, none without "
                        "lights: far from the origin your surfaces shadow themselves; start the "
                        "shadow ray at p + l*eps", {"changed": lit[0], "ours_changed": lit[1]},
                        f"{F.FAR_PROBES[0]}-far")]
    return []


def fit_inputs(ctx):
    """The input-side rewrites (CRLF, tabs, tag order, ...) of a probe with every kind of tag."""
    from ..inputs import check_inputs
    from ..rules import RULE_OF_MISTAKE

    import time

    name = "inputs-every-tag"
    image = ctx.student(name)
    t0 = time.perf_counter()
    found = check_inputs(ctx.folder / f"{name}.txt", ctx.tracer, image, ctx.bases.get(name))
    ctx.inputs_seconds = time.perf_counter() - t0
    out = [Finding(RULE_OF_MISTAKE[f.id], f"with {f.rewrite} your tracer {f.outcome}",
                   {"rewrite": f.rewrite, "outcome": f.outcome}, name, mistake=f.id)
           for f in found]
    if ctx.bases and not any(f.mistake == "tags-in-order" for f in out):
        out.append(Finding(Rule.INPUT, f"your tracer gives no image of {len(ctx.bases)} probes "
                           "as written (tags in another order than the sample files'); it "
                           "reads them in the sample files' layout",
                           {"probes": sorted(ctx.bases)}, sorted(ctx.bases)[0],
                           mistake="tags-in-order"))
    return out
