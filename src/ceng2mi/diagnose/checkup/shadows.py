"""The check-up's measurements of shadow rays, and of the offsets and edges only a catalogue
variant renders: confirmed where the student's image shows what the variant changes (see
fits.py for ``ctx``)."""

import numpy as np

from ..rules import Rule
from . import families as F
from .finding import Finding
from .fits import _f, confirms


def _lit_share(student, lit, shadowed, region):
    """Share of region where the student is nearer the lit value than the shadowed one."""
    s, a, b = (x[region].astype(float) for x in (student, lit, shadowed))
    return float(np.mean(np.abs(s - a) < np.abs(s - b)))


def fit_shadows(ctx):
    out = []
    name = "shadows-two-lights"
    student, ours = ctx.student(name).astype(float), ctx.ours(name).astype(float)
    open_ = ctx.ours_of(F.without_last_shape(F.without_last_shape(ctx.probes[name])))
    shadow1 = (open_[..., 1] - ours[..., 1] > 8) & (ours[..., 2] > 8)
    if shadow1.sum() >= 5:
        gain = np.median(student[..., 1][~shadow1 & (ours[..., 1] > 8)] /
                         ours[..., 1][~shadow1 & (ours[..., 1] > 8)])
        lit1 = _lit_share(student[..., 1], gain * open_[..., 1], gain * ours[..., 1], shadow1)
        blue_gone = float(np.mean(student[..., 2][shadow1] < 0.3 * ours[..., 2][shadow1]))
        if lit1 > 0.8:
            out.append(Finding(Rule.SHADOWS, "a sphere between light 1 and the surface casts "
                               f"no shadow ({_f(100 * lit1, 0)}% of its shadow lit): cast a "
                               "shadow ray to each light", {"lit_share": _f(lit1)}, name))
        elif blue_gone > 0.8:
            out.append(Finding(Rule.SHADOWS, "in light 1's shadow light 2's term is missing too: "
                               "one blocked light drops every light", {"dark_share": _f(blue_gone)},
                               name, mistake="one-shadow-all-lights"))
    beyond = ctx.variant(name, ("shadow-beyond-light",)).astype(float)
    region = (ours[..., 2] - beyond[..., 2] > 8) & ~shadow1
    if region.sum() >= 5:
        dark = float(np.mean(student[..., 2][region] < 0.5 * ours[..., 2][region]))
        if dark > 0.8:
            out.append(Finding(Rule.SHADOWS, "a sphere beyond light 2 casts a shadow: cut the "
                               "shadow ray at the light (0 < t < dist)", {"dark_share": _f(dark)},
                               name, mistake="shadow-beyond-light"))
    offsets = _offsets(ctx)
    out += offsets
    if offsets:
        return out  # the epsilon probe's occluder reads an offset, not a t <= eps test
    name = "shadows-epsilon-0.5"
    floor = ctx.ours(name)[..., 0] == 0  # (the occluder is red)
    student, ours = ctx.student(name)[..., 1].astype(float), ctx.ours(name)[..., 1].astype(float)
    open_ = ctx.ours_of(F.without_last_shape(ctx.probes[name]))[..., 1].astype(float)
    region = (open_ - ours > 8) & floor
    if region.sum() >= 5 and not any(f.measured.get("lit_share", 0) > 0.8 for f in out):
        lit = _lit_share(student, open_, ours, region)
        if lit > 0.8:
            out.append(Finding(Rule.SHADOWS, "with ShadowRayEpsilon 0.5 an occluder 0.75 above "
                               "the surface (0.25 past the shadow ray's origin) casts no shadow: "
                               "count every hit 0 < t < dist from the offset origin; do not "
                               "also skip t <= eps", {"lit_share": _f(lit)}, name))
    return out


_OFFSET_SENTENCES = {
    "shadow-offset-normal": "your shadow rays start at p + n*eps (along the normal): the shadows "
                            "of a sphere 0.05 above the floor under a grazing light move; start "
                            "at p + l*eps",
    "no-shadow-offset": "your shadow rays start at p itself: surfaces shadow themselves (acne); "
                        "start at p + l*eps",
}


def _offsets(ctx):
    out = []
    for name in ("shadows-grazing-eps-0.15", "shadows-two-lights"):
        for m in ("shadow-offset-normal", "no-shadow-offset"):
            if any(f.mistake == m for f in out):
                continue
            if confirms(ctx.student(name), ctx.ours(name), ctx.variant(name, (m,))):
                out.append(Finding(Rule.SHADOWS, _OFFSET_SENTENCES[m], {"probe": name}, name,
                                   mistake=m))
    if not any(f.mistake == "no-shadow-offset" for f in out):
        out += _acne(ctx)
    ctx.facts["shadow_ids"] = frozenset(f.mistake for f in out if f.mistake)
    return out


def _acne(ctx):
    """Dark speckles on lit surfaces near the origin, at least a third as many as the variant
    without a shadow offset shows (its exact pixels depend on the rounding of each tracer)."""
    name = "shadows-two-lights"
    student, ours = ctx.student(name).astype(float), ctx.ours(name).astype(float)
    variant = ctx.variant(name, ("no-shadow-offset",)).astype(float)
    lit = (ours[..., 1] > 20) & (ours[..., 2] > 20)
    if lit.sum() < 20:
        return []
    gain = np.median(student[..., 1][lit] / ours[..., 1][lit])

    def speckles(image):
        return float(np.mean(image[..., 1][lit] < 0.5 * gain * ours[..., 1][lit]))

    theirs, acne = speckles(student), speckles(variant) if gain > 0 else 0.0
    if acne > 0.02 and theirs >= max(0.02, acne / 3):
        ctx.facts["acne"] = theirs
        return [Finding(Rule.SHADOWS, f"{_f(100 * theirs, 1)}% of the lit pixels of a flat "
                        "quad are dark speckles: the surface shadows itself; start the shadow "
                        "ray at p + l*eps", {"speckled_share": _f(theirs, 3),
                                             "without_offset": _f(acne, 3)}, name)]
    return []


def fit_offsets(ctx):
    name = "reflection-offset"
    m = "reflection-offset-normal"
    shadow = tuple(ctx.facts.get("shadow_ids", ()))
    variant = ctx.variant(name, (m, *shadow))
    if confirms(ctx.student(name), ctx.variant(name, shadow), variant):
        return [Finding(Rule.MIRRORS, "your reflected rays start at p + n*eps (along the "
                        "normal): a sphere 0.05 before a mirror shows wrongly in it; start at "
                        "p + r*eps", {"probe": name}, name, mistake=m)]
    return []


def fit_cracks(ctx):
    name = "cracks"
    if not ctx.facts.get("camera_known"):  # (the file's camera is off the origin)
        ctx.skip("cracks", "the camera is not understood yet")
        return []
    if ctx.facts.get("nearest_found"):  # the rule is named already; its variants would guess
        ctx.skip("cracks", "which hit wins is wrong already (see above)")
        return []
    student, ours = ctx.student(name), ctx.ours(name)
    variant = ctx.variant(name, ("not-watertight",))
    rest = ~(variant != ours).any(axis=2)
    if np.mean(np.abs(student[rest].astype(int) - ours[rest]).max(axis=1) <= 2) < 0.95:
        ctx.skip("cracks", "the floor's shading differs from ours already (a dark floor would "
                           "pass for the background through a crack)")
        return []
    if confirms(student, ours, variant):
        return [Finding(Rule.NEAREST_HIT, "background shows through the shared edges of a "
                        "floor of triangles: the triangle test is not watertight (use Woop, "
                        "Benthin and Wald's test, reject only det == 0)", {"probe": name}, name,
                        mistake="not-watertight")]
    return []
