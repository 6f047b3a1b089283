"""The check-up's measurements of the specular lobe and of mirrors (see fits.py for ``ctx``)."""

import itertools

import numpy as np

from ..rules import Rule
from . import families as F
from .finding import Finding
from .fits import _f, _fit_gain, _flat, _geometry_ok, hits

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
            moved = ctx.variant(name, tuple(ctx.facts["shadow_ids"])) != ctx.ours(name)
            mask &= ~moved.any(axis=2)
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
                           {"pixels": int(region.sum()),
                            "dark_share": _f(np.mean(blue[region] < 1))},
                           name, mistake="specular-gated"))
    name = "specular-negative-nh"
    nh, _, _ = _lobe(ctx, name, (4.0, 0.5, F.Z - 1.5), "blinn", 2)
    light = ctx.student(name)[..., 2].astype(float)
    region = _flat(ctx, nh < -0.05) & (ctx.ours(name)[..., 2] == 0)
    if region.sum() >= 5 and np.mean(light[region] > 2) > 0.5:
        out.append(Finding(Rule.SPECULAR, "where n.h < 0 your tracer still adds a highlight "
                           "(pow of a negative n.h with an even exponent): use max(0, n.h)",
                           {"pixels": int(region.sum()),
                            "lit_share": _f(np.mean(light[region] > 2))},
                           name))
    return out


# ---- mirrors -----------------------------------------------------------------------------

def _mirror_model(depth, shift=0, limit_bg=False, miss_black=False, refl_ambient=1.0,
                  clamp=False, green=0.0):
    """(red, green, blue) of the centre of the mirror probe under a student's mirror rules;
    green: the second mirror's own diffuse green."""
    bg = np.array([0.0, 0.0, F.BACKGROUND_BLUE])
    miss = np.zeros(3) if miss_black else bg
    limit = depth + shift

    def hit(k, local, nxt):
        if limit_bg and k > limit:
            return bg
        c = local.copy()
        if (k < limit) or limit_bg:
            c = c + 0.5 * nxt(k + 1)
        return np.clip(c, 0, 255) if clamp else c

    def second(k):
        return hit(k, np.array([F.MIRROR_LOCAL * refl_ambient, green, 0.0]), lambda _: miss)

    return np.floor(np.clip(hit(0, np.zeros(3), second), 0, 255))


def fit_mirrors(ctx):
    if "hits-behind-origin" in ctx.facts.get("hit_ids", ()):  # reflected rays hit their own
        return _mirrors_as_ours(ctx)                           # mirror behind their origin
    seen = {}
    for depth in (0, 1, 2):
        img = ctx.student(f"mirror-depth-{depth}")
        h, w, _ = img.shape
        seen[depth] = np.median(img[h // 4:3 * h // 4, w // 4:3 * w // 4].reshape(-1, 3),
                                axis=0)
    # The second mirror's red is its ka * Ia: read only where the ambient family found ka * Ia
    # itself (a kd * Ia ambient measures 0.5 there and 0 here)
    factor = ctx.facts.get("ambient_factor")
    use_red = factor is not None and abs(factor - 1) < 0.02
    factor = 1.0
    # the second mirror's green (its diffuse, ~160): ours at depth 1 shows half of it; read
    # where the diffuse family found kd * I / d^2 itself
    use_green = bool(ctx.facts.get("diffuse_ok"))
    o = ctx.ours("mirror-depth-1")
    h, w, _ = o.shape
    green = 2 * float(np.median(o[h // 4:3 * h // 4, w // 4:3 * w // 4, 1])) + 1
    correct = {d: _mirror_model(d, refl_ambient=factor, green=green) for d in seen}
    cols = [2] + [0] * use_red + [1] * use_green

    def close(model):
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
        if close(lambda d: _mirror_model(d, shift, limit_bg, black, amb, clamp, green)):
            cost = (shift != 0) + limit_bg + black + no_amb + clamp
            if best is None or cost < best[0]:
                best = (cost, shift, limit_bg, black, no_amb, clamp)
    out = []
    name = "mirror-depth-1"
    if best is None:
        def levels(values):
            return ", ".join(str(tuple(int(x) for x in values[d])) for d in seen)

        return [Finding(Rule.MIRRORS, "your mirrors at depth 0, 1 and 2 show (red, green, blue) "
                        f"{levels(seen)}; expected {levels(correct)}", measured, name)] \
            + _highlight(ctx)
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
            found = ", ".join(sorted(ctx.facts["hit_ids"]))
            ctx.skip("mirrors", f"{name} differs from ours with {found} (found above), which "
                                "the bounce model cannot separate")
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
