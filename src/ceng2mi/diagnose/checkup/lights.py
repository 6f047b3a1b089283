"""The check-up's measurements of the light-dependent rules: specular lobe, shadows, mirrors
(see fits.py for ``ctx``)."""

import itertools

import numpy as np

from ..rules import Rule
from . import families as F
from .finding import Finding
from .fits import _f, _fit_gain, _flat, _geometry_ok, confirms, hits

LOBES = ("blinn", "half-vector-unnormalized", "light-dir-unnormalized", "phong-reflection-vector",
         "half-vector-halved")
_LOBE_SENTENCES = {  # the lobes no catalogue mistake renders
    "half-vector-halved": "your half vector is (l + wo) / 2, not normalised: n.h is too small; "
                          "use h = normalize(l + wo)",
}


def _lobe(ctx, name, light, law, phong):
    """The specular lobe ks-free, per pixel of a flat probe, under one hypothesis."""
    p, wo = hits(ctx, name, F.Z)
    to = np.asarray(light) - p
    d = np.linalg.norm(to, axis=2, keepdims=True)
    l = to / d
    n = np.array([0.0, 0.0, 1.0])
    if law == "blinn":
        h = l + wo
        nh = (h @ n) / np.linalg.norm(h, axis=2)
    elif law == "half-vector-unnormalized":
        nh = (l + wo) @ n
    elif law == "half-vector-halved":
        nh = ((l + wo) @ n) / 2
    elif law == "light-dir-unnormalized":
        h = to + wo
        nh = (h @ n) / np.linalg.norm(h, axis=2)
    else:
        r = 2 * (l @ n)[..., None] * n - l
        nh = (r * wo).sum(axis=2)
    # light-dir-unnormalized's 1/d comes from n.l alone: its highlight still falls as 1/d^2
    falloff = 2.0 if law == "light-dir-unnormalized" else ctx.facts.get("falloff", 2.0)
    return nh, (l @ n), 1 / d[..., 0] ** falloff


def fit_specular(ctx):
    if not _geometry_ok(ctx):
        _unconfirmed_falloff(ctx)
        return []
    out = _lobes(ctx)
    if ctx.facts.get("lobe") != "blinn":
        _unconfirmed_falloff(ctx)
    return out


def _unconfirmed_falloff(ctx):
    """A 1/d falloff is inverse-distance only beside a Blinn lobe (light-dir-unnormalized's
    falloff is 1/d too, and moves the lobe)."""
    falloff = ctx.facts.get("diffuse_finding")
    if falloff is not None and falloff.mistake == "inverse-distance":
        falloff.mistake = None


def _lobes(ctx):
    fits = {}
    for phong in (5, 40):
        name = f"specular-phong-{phong}"
        blue = ctx.student(name)[..., 2].astype(float)
        mask = blue < 250
        if ctx.facts.get("shadow_ids"):
            mask &= ~(ctx.variant(name, tuple(ctx.facts["shadow_ids"])) != ctx.ours(name)).any(axis=2)
        for law in LOBES:
            nh, _, att = _lobe(ctx, name, F.SPECULAR_LIGHT, law, phong)
            for step in np.arange(-2, 2.01, 0.25):
                p = phong * 2.0 ** step
                model = _flat(ctx, np.clip(nh, 0, None) ** p * att)
                g, rms = _fit_gain(model, blue, mask)
                key = (law, float(step))
                fits.setdefault(key, []).append((g, rms))
    (law, step), parts = min(fits.items(), key=lambda kv: sum(r for _, r in kv[1]))
    rms = max(r for _, r in parts)
    ctx.facts["lobe"] = law if rms < 2.0 else None
    blinn = fits[("blinn", 0.0)]
    measured = {"lobe": law, "exponent_factor": _f(2 ** step), "rms": _f(rms),
                "rms_blinn": _f(max(r for _, r in blinn))}
    ctx.facts["lobe_fit"] = measured
    out = []
    rms_blinn = max(r for _, r in blinn)
    gain = float(np.mean([g for g, _ in blinn])) / (F.PEAK * 4)  # the model leaves out ks * I
    peak = max(ctx.ours(f"specular-phong-{p}")[..., 2].max() for p in (5, 40))
    seen = max(ctx.student(f"specular-phong-{p}")[..., 2].max() for p in (5, 40))
    ctx.facts["specular_off"] = rms_blinn > 1.0 or seen < 3
    if seen < 3 <= peak:
        ctx.facts["specular_off"] = True
        return [Finding(Rule.SPECULAR, f"your highlight is missing on a flat quad lit from 2 "
                        f"above (ours peaks at {int(peak)}): ks * max(0, n.h)^phong * I / d^2 "
                        "with h = normalize(l + wo), wo = -dir", {"peak_ours": int(peak),
                                                                   "peak_yours": int(seen)},
                        "specular-phong-40")]
    if rms_blinn <= 1.0 and abs(gain - 1) > 0.1 and ctx.facts.get("diffuse_ok"):
        ctx.facts["specular_off"] = True
        return [Finding(Rule.SPECULAR, f"your highlight has the right shape but {_f(gain)} "
                        "times its height: ks * max(0, n.h)^phong * I / d^2", {**measured,
                                                                               "gain": _f(gain)},
                        "specular-phong-40")]
    if rms_blinn > 1.0 and rms < 2.0 and rms < 0.5 * rms_blinn:
        if law != "blinn" and step == 0:
            from ..catalogue import CATALOGUE

            falloff = ctx.facts.get("diffuse_finding")
            if law == "light-dir-unnormalized" and falloff is not None:
                falloff.mistake = law  # the 1/d falloff and this lobe: one mistake
                falloff.sentence = CATALOGUE[law].summary + " (fitted: " + falloff.sentence + ")"
            elif law in _LOBE_SENTENCES:
                out.append(Finding(Rule.SPECULAR, _LOBE_SENTENCES[law] + " (fitted lobe)",
                                   measured, "specular-phong-40"))
            elif law != "light-dir-unnormalized":
                out.append(Finding(Rule.SPECULAR, CATALOGUE[law].summary + " (fitted lobe)",
                                   measured, "specular-phong-40", mistake=law))
        else:
            out.append(Finding(Rule.SPECULAR, f"your highlight is as wide as an exponent "
                               f"{_f(2 ** step)} times the material's phong ({law} lobe)",
                               measured, "specular-phong-40"))
    elif rms_blinn > 4.0:
        out.append(Finding(Rule.SPECULAR, "your highlight on a flat quad fits no Blinn-Phong "
                           f"lobe (off by {_f(rms, 1)} levels at best): ks * max(0, n.h)^phong "
                           "* I / d^2 with h = normalize(l + wo)", measured, "specular-phong-40"))
    if not ctx.facts["specular_off"] and not ctx.facts.get("shadow_ids"):
        out += _gates(ctx)  # (a light below the surface, seen through a shadow ray offset)
    return out


def _gates(ctx):
    out = []
    name = "specular-light-below"
    blue = ctx.student(name)[..., 2].astype(float)
    ours = ctx.ours(name)[..., 2].astype(float)
    region = ours > 3
    if region.sum() >= 5 and np.mean(blue[region] < 1) > 0.9:
        out.append(Finding(Rule.SPECULAR, "with the light below the surface (n.l < 0) your "
                           "highlight is missing: the specular term is not gated by n.l > 0",
                           {"pixels": int(region.sum()), "dark_share": _f(np.mean(blue[region] < 1))},
                           name, mistake="specular-gated"))
    name = "specular-negative-nh"
    nh, _, _ = _lobe(ctx, name, (4.0, 0.5, F.Z - 1.5), "blinn", 2)
    light = ctx.student(name)[..., 2].astype(float)
    region = _flat(ctx, nh < -0.05) & (ctx.ours(name)[..., 2] == 0)
    if region.sum() >= 5 and np.mean(light[region] > 2) > 0.5:
        out.append(Finding(Rule.SPECULAR, "where n.h < 0 your tracer still adds a highlight "
                           "(pow of a negative n.h with an even exponent): use max(0, n.h)",
                           {"pixels": int(region.sum()), "lit_share": _f(np.mean(light[region] > 2))},
                           name))
    return out


# ---- shadows -----------------------------------------------------------------------------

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


# ---- mirrors -----------------------------------------------------------------------------

def _mirror_model(depth, shift=0, limit_bg=False, miss_black=False, refl_ambient=1.0,
                  clamp=False):
    """(red, blue) of the centre of the mirror probe under a student's mirror rules."""
    bg = np.array([0.0, F.BACKGROUND_BLUE])
    miss = np.zeros(2) if miss_black else bg
    limit = depth + shift

    def hit(k, local, nxt):
        if limit_bg and k > limit:
            return bg
        c = local.copy()
        if (k < limit) or limit_bg:
            c = c + 0.5 * nxt(k + 1)
        return np.clip(c, 0, 255) if clamp else c

    def second(k):
        return hit(k, np.array([F.MIRROR_LOCAL * refl_ambient, 0.0]), lambda _: miss)

    return np.floor(np.clip(hit(0, np.zeros(2), second), 0, 255))


def fit_mirrors(ctx):
    if "hits-behind-origin" in ctx.facts.get("hit_ids", ()):  # reflected rays hit their own
        return _mirrors_as_ours(ctx)                           # mirror behind their origin
    seen = {}
    for depth in (0, 1, 2):
        img = ctx.student(f"mirror-depth-{depth}")
        h, w, _ = img.shape
        seen[depth] = np.median(img[h // 4:3 * h // 4, w // 4:3 * w // 4][..., [0, 2]]
                                .reshape(-1, 2), axis=0)
    # The second mirror's red is its ka * Ia: read only where the ambient family found ka * Ia
    # itself (a kd * Ia ambient measures 0.5 there and 0 here)
    factor = ctx.facts.get("ambient_factor")
    use_red = factor is not None and abs(factor - 1) < 0.02
    factor = 1.0
    correct = {d: _mirror_model(d, refl_ambient=factor) for d in seen}

    def close(model):
        cols = [0, 1] if use_red else [1]
        return all(np.abs(model(d)[cols] - seen[d][cols]).max() <= 1.5 for d in seen)

    measured = {f"depth_{d}": [float(x) for x in v] for d, v in seen.items()}
    if close(lambda d: correct[d]):
        return _highlight(ctx) + _clamp_per_light(ctx, [])
    best = None
    for shift, limit_bg, black, no_amb, clamp in itertools.product((0, 1, -1), (False, True),
                                                                  (False, True), (False, True),
                                                                  (False, True)):
        if no_amb and (not use_red or factor < 0.05):
            continue
        amb = 0.0 if no_amb else factor
        if close(lambda d: _mirror_model(d, shift, limit_bg, black, amb, clamp)):
            cost = (shift != 0) + limit_bg + black + no_amb + clamp
            if best is None or cost < best[0]:
                best = (cost, shift, limit_bg, black, no_amb, clamp)
    out = []
    name = "mirror-depth-1"
    if best is None:
        return [Finding(Rule.MIRRORS, "your mirrors at depth 0, 1 and 2 show (red, blue) "
                        f"{', '.join(str(tuple(int(x) for x in seen[d])) for d in seen)}; "
                        f"expected {', '.join(str(tuple(int(x) for x in correct[d])) for d in seen)}",
                        measured, name)] + _highlight(ctx)  # (the levels are off already)
    _, shift, limit_bg, black, no_amb, clamp = best
    if shift == 1:
        out.append(Finding(Rule.MIRRORS, "your mirrors reflect one bounce more than "
                           "#MaxRecursionDepth allows (counted bounces: depth + 1)", measured,
                           name, mistake="mirror-depth-off-by-one"))
    if shift == -1:
        out.append(Finding(Rule.MIRRORS, "your mirrors reflect one bounce fewer than "
                           "#MaxRecursionDepth allows", measured, name))
    if limit_bg:
        out.append(Finding(Rule.MIRRORS, "a ray past the depth limit returns the background "
                           "colour instead of its hit's own colour: stop reflecting at the "
                           "limit, but shade the hit", measured, "mirror-depth-0"))
    if black:
        out.append(Finding(Rule.MIRRORS, "a reflected ray that hits nothing adds black, not "
                           "the background colour", measured, "mirror-depth-2",
                           mistake="reflection-miss-black"))
    if no_amb:
        out.append(Finding(Rule.MIRRORS, "a surface seen in a mirror has no ambient term",
                           measured, name, mistake="ambient-missing-in-reflections"))
    if clamp:
        out.append(Finding(Rule.MIRRORS, "a red of 400 seen in a mirror of km 0.5 comes out "
                           "as 127, not 200: the colour is clamped at every bounce", measured,
                           name, mistake="clamp-per-bounce"))
    return out + _highlight(ctx) + _clamp_per_light(ctx, out)


def _clamp_per_light(ctx, found):
    """A surface lit to 400 by one light, seen in a km 0.5 mirror: 200, or 127 when each light's
    term is clamped at 255 (clamping per bounce does the same: then this cannot tell)."""
    if any(f.mistake == "clamp-per-bounce" for f in found):
        return []
    name = "mirror-lit-400"
    s, o = ctx.student(name), ctx.ours(name)
    h, w, _ = s.shape
    centre = (slice(h // 4, 3 * h // 4), slice(w // 4, 3 * w // 4), 1)
    yours, ours = float(np.median(s[centre])), float(np.median(o[centre]))
    if abs(yours - 127) <= 2 and ours > 150:
        return [Finding(Rule.OUTPUT, f"a surface lit to 400 by one light shows as {int(yours)} "
                        f"in a mirror of km 0.5 (ours {int(ours)}): each light's term is clamped "
                        "at 255 before the sum; clamp only the final pixel",
                        {"yours": yours, "ours": ours}, name, mistake="clamp-per-light")]
    return []


def _mirrors_as_ours(ctx):
    for depth in (0, 1, 2):
        name = f"mirror-depth-{depth}"
        s, o = ctx.student(name), ctx.ours(name)
        h, w, _ = s.shape
        centre = (slice(h // 4, 3 * h // 4), slice(w // 4, 3 * w // 4))
        if np.abs(s[centre].astype(int) - o[centre]).max() > 1:
            ctx.skip("mirrors", f"{name} differs from ours with {', '.join(sorted(ctx.facts['hit_ids']))} "
                                "(found above), which the bounce model cannot separate")
            return []
    return _highlight(ctx)


def _highlight(ctx):
    name = "mirror-highlight"
    known = ctx.facts.get("diffuse_finding")
    ids = (known.mistake,) if known is not None and known.mistake else ()
    s, o = ctx.student(name)[..., 1].astype(float), ctx.variant(name, ids)[..., 1].astype(float)
    region = (o > 5) | (s > 5)
    if region.sum() < 5 or ctx.facts.get("specular_off") or not _geometry_ok(ctx):
        return []
    g, _ = _fit_gain(o, s, region)
    off = float(np.mean(np.abs(s[region] - g * o[region]) > 3 + 0.1 * g * o[region]))
    if off > 0.5:
        return [Finding(Rule.MIRRORS, "the highlight seen in a mirror is not where it should "
                        "be: at a reflected hit the view vector is the reflected ray's (-r), "
                        "not the direction to the camera",
                        {"pixels": int(region.sum()), "off_share": _f(off)}, name)]
    return []
