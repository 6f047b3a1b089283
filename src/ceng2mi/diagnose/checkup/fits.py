"""The check-up's measurements: one function per family, from the student's probe images and
ours to findings (``Finding``), each with the numbers it measured.

``ctx`` (run.Context) gives ``student(name)`` (None: no image), ``ours(name)`` (rendered with
the camera mistakes already found, so later families compare pixel for pixel), ``variant(name,
ids)``, ``ours_of(probe)`` for a probe changed on the fly, and ``facts`` that later families
read (the camera, the ambient factor, the falloff exponent).
"""

import itertools

import numpy as np

from ..rules import Rule
from . import families as F
from .finding import Finding
from .scenes import plane_hits

GEOMETRIC_CAMERA = ("no-pixel-half", "basis-unnormalized", "square-pixels")
MARKER_TOLERANCE = 0.35  # px: a camera model matches when every marker lands this close


def _f(x, digits=2):
    return float(round(float(x), digits))


# ---- camera ------------------------------------------------------------------------------

def _centroids(image):
    """{hue index: (row, col)} of the marker blobs (hue = which channels are lit)."""
    lit = image.astype(int) > 25
    out = {}
    for k, hue in enumerate(F.MARKER_HUES):
        mask = np.all(lit == np.array(hue, bool), axis=2)
        if mask.sum() >= 4:
            rows, cols = np.nonzero(mask)
            out[k] = (rows.mean(), cols.mean())
    return out


def _index_ops(image, flipped, mirrored):
    image = image[::-1] if flipped else image
    return image[:, ::-1] if mirrored else image


def _camera_model(ctx, name):
    """(the smallest set of camera ids whose markers land within MARKER_TOLERANCE of the
    student's, largest error) or None; the student's and our centroids."""
    seen = _centroids(ctx.student(name))
    ours = _centroids(ctx.variant(name, ()))
    if len(seen) < 3:
        return None, seen, ours
    for size in range(0, 4):
        best = None
        for geo in itertools.combinations(GEOMETRIC_CAMERA, size):
            base = ctx.variant(name, geo)
            for flipped, mirrored in itertools.product((False, True), repeat=2):
                pred = _centroids(_index_ops(base, flipped, mirrored))
                if not seen.keys() <= pred.keys():
                    continue
                err = max(np.hypot(*np.subtract(seen[k], pred[k])) for k in seen)
                ids = set(geo) | ({"image-flipped"} if flipped else set()) \
                    | ({"image-mirrored"} if mirrored else set())
                if err <= MARKER_TOLERANCE and (best is None or len(ids) < len(best[0])):
                    best = (frozenset(ids), err)
        if best is not None:
            return best, seen, ours
    return None, seen, ours


def fit_camera(ctx):
    """The markers seen from a camera at the file's origin (every later probe's camera), then
    from one off the origin (a camera position added twice moves only those)."""
    ctx.facts["camera_known"] = False
    model, seen, ours = _camera_model(ctx, "camera-markers-origin")
    away, seen_away, ours_away = _camera_model(ctx, "camera-markers")  # (before camera_ids)
    if model is None:
        ctx.facts["camera_ids"] = None
        return [_camera_unplaced("camera-markers-origin", seen, ours)]
    ids, err = model
    ctx.facts["camera_ids"] = ids
    out = [_camera_finding(m, err, "camera-markers-origin") for m in sorted(ids)]
    seen, ours = seen_away, ours_away
    if away is not None and away[0] == ids:
        ctx.facts["camera_known"] = True
        return out
    finding = _camera_unplaced("camera-markers", seen, ours)
    finding.sentence = ("with the camera at the origin your markers land right, with the camera "
                        "at (0.7, 1.3, 7) " + finding.sentence + ": the camera position is "
                        "added twice, or the rays do not start at e")
    return out + [finding]


def _camera_unplaced(name, seen, ours):
    if len(seen) < 3:
        return Finding(Rule.CAMERA, f"only {len(seen)} of the 5 coloured markers show in your "
                       "image of the camera probe: the primary rays miss them",
                       {"markers_found": len(seen)}, name)
    common = sorted(seen.keys() & ours.keys())
    o = np.array([ours[k] for k in common])
    s = np.array([seen[k] for k in common])
    fit = {}
    for axis, label in ((1, "x"), (0, "y")):
        a, b = np.polyfit(o[:, axis], s[:, axis], 1)
        fit[f"scale_{label}"], fit[f"offset_{label}_px"] = _f(a, 3), _f(b, 1)
    shift = _f(np.abs(s - o).max(), 1)
    return Finding(Rule.CAMERA, f"the markers land up to {shift} px from where they should "
                   f"(fitted: x scaled {fit['scale_x']}, y scaled {fit['scale_y']}): check the "
                   "basis u, v, w and the image plane's corner q = m + l*u + t*v",
                   {**fit, "largest_shift_px": shift}, name)


_CAMERA_SENTENCES = {
    "no-pixel-half": "every marker lands half a pixel right and down: the rays go through the "
                     "pixels' corners; add 0.5 to the column and the row",
    "basis-unnormalized": "the markers are drawn smaller, by 1/|cross(up, w)|: normalise u",
    "square-pixels": "the markers' rows are squeezed by (t-b)/ny / ((r-l)/nx): step rows by "
                     "(t-b)/ny",
    "image-flipped": "the markers are upside down: write the top row (j = 0) first",
    "image-mirrored": "the markers are mirrored left to right: u = cross(up, w), i = 0 left",
}


def _camera_finding(m, err, name):
    from ..rules import RULE_OF_MISTAKE

    return Finding(RULE_OF_MISTAKE[m], _CAMERA_SENTENCES[m],
                   {"largest_marker_error_px": _f(err)}, name, mistake=m)


# ---- helpers -----------------------------------------------------------------------------

def _geometry_ok(ctx):
    """Per-pixel geometry of the flat probes (camera at the origin) is known: the camera there
    is RULES.md's or a combination of catalogue camera mistakes (scenes.pixel_rays models
    them)."""
    return ctx.facts.get("camera_ids", frozenset()) is not None


def hits(ctx, name, z):
    """plane_hits of a flat probe as the student's camera casts them."""
    return plane_hits(ctx.probes[name].camera, z, ctx.facts.get("camera_ids") or frozenset())


def _flat(ctx, values):
    """A (ny, nx) array of the correct camera laid out as the student's tracer lays it out."""
    ids = ctx.facts.get("camera_ids") or frozenset()
    return _index_ops(values, "image-flipped" in ids, "image-mirrored" in ids)


def _fit_gain(model, data, mask):
    m, d = model[mask], data[mask]
    if not mask.any() or (m * m).sum() == 0:
        return 0.0, np.inf
    g = (m * d).sum() / (m * m).sum()
    return g, float(np.sqrt(np.mean((g * m - d) ** 2)))


def confirms(student, ours, variant, region=None):
    """Does the student's image show what a catalogue variant changes? Over the pixels the
    variant changes (within region): at least 80 % nearer the variant than ours, and on average
    at most half as far from it (other mistakes may move those pixels too: then no name)."""
    changed = (variant != ours).any(axis=2)
    if region is not None:
        changed &= region
    if changed.sum() < 5:
        return False
    s, v, o = (x[changed].astype(float) for x in (student, variant, ours))
    to_v, to_o = np.abs(s - v).sum(axis=1), np.abs(s - o).sum(axis=1)
    return bool(np.mean(to_v < to_o) >= 0.8 and to_v.mean() <= 0.5 * to_o.mean())


# ---- ambient -----------------------------------------------------------------------------

def fit_ambient(ctx):
    reds = {n: ctx.student(f"ambient-{n}-lights")[..., 0].astype(float) for n in (0, 1, 2)}
    med = {n: float(np.median(r)) for n, r in reds.items()}
    spread = {n: float(np.percentile(r, 95) - np.percentile(r, 5)) for n, r in reds.items()}
    factor = {n: med[n] / F.AMBIENT_VALUE for n in med}
    measured = {"median_red": med, "expected": F.AMBIENT_VALUE,
                "factor": {n: _f(f) for n, f in factor.items()}}
    name = "ambient-0-lights"
    if all(s <= 2 for s in spread.values()):
        ctx.facts["ambient_factor"] = factor[1]
        if all(abs(med[n] - 120) <= 1 for n in med):
            return []
        if all(f < 0.02 for f in factor.values()):
            return [Finding(Rule.AMBIENT, "your image has no ambient term: ka * Ia (120.25 in "
                            "red here) is missing", measured, name, mistake="ambient-missing")]
        if factor[0] < 0.02 and abs(factor[1] - 1) < 0.03 and abs(factor[2] - 2) < 0.05:
            return [Finding(Rule.AMBIENT, "your ambient term is added once per light (0, 1 and "
                            "2 times ka * Ia with 0, 1 and 2 lights): add it once, before the "
                            "light loop", measured, "ambient-2-lights",
                            mistake="ambient-per-light")]
        return [Finding(Rule.AMBIENT, f"your ambient term is {_f(factor[0])}, {_f(factor[1])} "
                        f"and {_f(factor[2])} times ka * Ia with 0, 1 and 2 lights: it should be "
                        "ka * Ia once per hit", measured, name)]
    ctx.facts["ambient_factor"] = None
    lo, hi = float(reds[0].min()), float(reds[0].max())
    measured.update(lowest=lo, highest=hi)
    point = _ambient_as_light(ctx, reds[0]) if _geometry_ok(ctx) else None
    if point:
        where, law = point
        measured.update(varies_like=law, light_at=where)
        return [Finding(Rule.AMBIENT, f"your ambient term varies like a point light at "
                        f"{where} ({law}): on a flat quad it goes from {lo:g} to {hi:g} where "
                        "ka * Ia is 120.25 everywhere; the ambient light has no position",
                        measured, name)]
    return [Finding(Rule.AMBIENT, f"your ambient term is not constant: on a flat quad it goes "
                    f"from {lo:g} to {hi:g} where ka * Ia is 120.25 everywhere", measured, name)]


def _ambient_as_light(ctx, red):
    """(where, law) of the point light the student's ambient falls off from, or None."""
    probe = ctx.probes["ambient-0-lights"]
    origin = np.asarray(probe.origin)
    p, _ = hits(ctx, "ambient-0-lights", F.AMBIENT_Z)
    mask = (red > 1) & (red < 250)
    best = None
    for where in (origin, np.zeros(3)):  # the file's (0, 0, 0) (the camera), and the quad's
        to = np.asarray(where) - p
        d = np.linalg.norm(to, axis=2)
        cos = np.clip(to[..., 2] / d, 0, None)  # the quad's normal is +z
        for law, model in (("cos/d^2", cos / d ** 2), ("1/d^2", 1 / d ** 2), ("cos/d", cos / d),
                           ("cos", cos)):
            g, rms = _fit_gain(_flat(ctx, model), red, mask)
            if rms < 3 and (best is None or rms < best[0]):
                best = (rms, tuple(_f(x, 1) for x in where - origin), law)
    return best[1:] if best else None


# ---- diffuse -----------------------------------------------------------------------------

def fit_diffuse(ctx):
    peaks = {}
    for dist in F.DISTANCES:
        name = f"diffuse-at-{dist:g}"
        s, o = ctx.student(name)[..., 1].max(), ctx.ours(name)[..., 1].max()
        peaks[dist] = (float(s), float(o))
    gain = peaks[1.0][0] / peaks[1.0][1]
    usable = [(d, s / o) for d, (s, o) in peaks.items() if 3 <= s <= 250]
    if len(usable) < 2 or gain <= 0:
        return [Finding(Rule.DIFFUSE, "your diffuse term shows no usable highlight on a flat "
                        "quad lit from 1, 2 and 4 above it", {"peaks": peaks}, "diffuse-at-1",
                        trusted=gain > 0)] if abs(gain - 1) > 0.05 else []
    logd = np.log([d for d, _ in usable])
    slope = np.polyfit(logd, np.log([r for _, r in usable]), 1)[0]
    k = 2 - slope
    ctx.facts["falloff"] = k
    sphere = ctx.student("diffuse-sphere-r2")[..., 1].max() / max(
        1, ctx.ours("diffuse-sphere-r2")[..., 1].max())
    measured = {"falloff_exponent": _f(k), "gain": _f(gain), "sphere_r2_ratio": _f(sphere / gain),
                "peaks_student_ours": {str(d): v for d, v in peaks.items()}}
    out = []
    if abs(k - 2) > 0.15:
        mistake = "inverse-distance" if abs(k - 1) < 0.1 else None
        out.append(Finding(Rule.DIFFUSE, f"your light falls off as 1/d^{_f(k, 1)} (measured "
                           "with the light 1, 2 and 4 from a quad); RULES.md: I / d^2",
                           measured, "diffuse-at-4", mistake=mistake))
        ctx.facts["diffuse_finding"] = out[-1]
    elif abs(gain - 1) > 0.05:
        out.append(Finding(Rule.DIFFUSE, f"your diffuse term is {_f(gain)} times kd * I * "
                           "max(0, n.l) / d^2", measured, "diffuse-at-1"))
    ctx.facts["diffuse_ok"] = not out and abs(k - 2) < 0.02 and abs(gain - 1) < 0.02
    ratio = sphere / gain if gain else 0
    if abs(ratio - 1) > 0.08:
        mistake = "sphere-normal-unnormalized" if abs(ratio - 2) < 0.15 else None
        out.append(Finding(Rule.DIFFUSE, f"on a sphere of radius 2 your diffuse term is "
                           f"{_f(ratio)} times what it is on a flat quad: n = (p - c) / radius",
                           measured, "diffuse-sphere-r2", mistake=mistake))
    return out
