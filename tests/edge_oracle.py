"""An exact oracle for rays at triangle edges: hit or miss, and the nearest triangle, decided in
rational arithmetic (``fractions.Fraction``) on the exact double values of the ray and of the
vertices, so that "watertight" is checked against the geometry itself, not against a second
floating-point formula.

A ray (o, d) hits the closed triangle (a, b, c) when the three edge values
d.((p - o) x (q - o)) (p -> q: a -> b, b -> c, c -> a) are all >= 0 or all <= 0 and not all 0;
its distance is t = n.(a - o) / n.d with n = (b - a) x (c - a), and it counts when t > 0.
Double precision is used only to skip work where it cannot change the answer: a triangle is
treated as surely hit or surely missed only where every edge value is 1e6 times further from 0
than its rounding could move it, and two distances only order themselves in double when they
are apart by 1e-9 of their size; everything else is decided exactly. Triangles only (a sphere's
distance is irrational).

API: ``Oracle(triangles)`` with ``triangles`` a list of (a, b, c) float64 3-vectors in file
order; ``oracle.closest(o, d)`` -> (index or -1, tied indices) per ray;
``oracle.occluded(o, d, tmax)`` -> bool per ray; ``expected_colours(path)`` -> what each pixel
of a torture scene may be (below).
"""

from fractions import Fraction

import numpy as np


def _exact_edge(p, q, o, d):
    a = [Fraction(p[k]) - Fraction(o[k]) for k in range(3)]
    b = [Fraction(q[k]) - Fraction(o[k]) for k in range(3)]
    d = [Fraction(c) for c in d]
    return (d[0] * (a[1] * b[2] - a[2] * b[1]) + d[1] * (a[2] * b[0] - a[0] * b[2])
            + d[2] * (a[0] * b[1] - a[1] * b[0]))


def exact_t(tri, o, d):
    """The exact t of the ray's line with the triangle's plane (None when parallel)."""
    a, b, c = ([Fraction(x) for x in v] for v in tri)
    o, d = [Fraction(x) for x in o], [Fraction(x) for x in d]
    e1 = [b[k] - a[k] for k in range(3)]
    e2 = [c[k] - a[k] for k in range(3)]
    n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]]
    denominator = sum(n[k] * d[k] for k in range(3))
    if denominator == 0:
        return None
    return sum(n[k] * (a[k] - o[k]) for k in range(3)) / denominator


def exact_hit(tri, o, d):
    """Whether the ray's line passes through the closed triangle (exact)."""
    signs = []
    for p, q in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
        e = _exact_edge(p, q, o, d)
        signs.append((e > 0) - (e < 0))
    if all(s == 0 for s in signs):
        return False
    return all(s >= 0 for s in signs) or all(s <= 0 for s in signs)


class Oracle:
    def __init__(self, triangles):
        self.tris = [tuple(np.asarray(v, dtype=np.float64) for v in t) for t in triangles]

    def _candidates(self, index, o, d):
        """Rays through the triangle's box padded by 1e-6 of its size (skips far rays only)."""
        a, b, c = self.tris[index]
        lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
        pad = 1e-6 * (1.0 + np.abs(np.concatenate([lo, hi])).max())
        with np.errstate(divide="ignore", invalid="ignore"):
            t1, t2 = (lo - pad - o) / d, (hi + pad - o) / d
            near = np.nanmax(np.minimum(t1, t2), axis=1)
            far = np.nanmin(np.maximum(t1, t2), axis=1)
        return np.flatnonzero(~((near > far) | (far < 0)))

    def _hits(self, index, o, d, rows):
        """(rows hit, approximate t) for triangle ``index``; hit decided exactly."""
        tri = self.tris[index]
        ro, rd = o[rows], d[rows]
        values, sizes = [], []
        for p, q in ((tri[0], tri[1]), (tri[1], tri[2]), (tri[2], tri[0])):
            pa, qa = p - ro, q - ro
            cr = np.cross(pa, qa)
            values.append(np.einsum("ij,ij->i", rd, cr))
            sizes.append(np.einsum("ij,ij->i", np.abs(rd), np.abs(pa)[:, [1, 2, 0]] * np.abs(qa)[:, [2, 0, 1]]
                                   + np.abs(pa)[:, [2, 0, 1]] * np.abs(qa)[:, [1, 2, 0]]))
        values, sizes = np.stack(values), np.stack(sizes)
        margin = 1e6 * 1e-15 * sizes  # rounding moves each value by < 1e-15 of its size
        pos, neg = values > margin, values < -margin
        sure_in = pos.all(axis=0) | neg.all(axis=0)
        sure_out = pos.any(axis=0) & neg.any(axis=0)
        hit = sure_in.copy()
        for r in np.flatnonzero(~sure_in & ~sure_out):
            hit[r] = exact_hit(tri, ro[r], rd[r])
        e1, e2 = tri[1] - tri[0], tri[2] - tri[0]
        n = np.cross(e1, e2)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = ((tri[0] - ro) @ n) / (rd @ n)
        return rows[hit], t[hit]

    def _per_ray_hits(self, o, d):
        hits = [[] for _ in range(len(o))]  # (approximate t, index) per ray
        for index in range(len(self.tris)):
            rows = self._candidates(index, o, d)
            if len(rows):
                for r, t in zip(*self._hits(index, o, d, rows)):
                    hits[r].append((t, index))
        return hits

    def _order(self, r, o, d, found):
        """[(t, exact?, index)] of the hits with t > 0, nearest first: t exact wherever double
        cannot tell (near 0, or within 1e-9 of another hit's t)."""
        kept = []
        for t, index in found:
            close = not np.isfinite(t) or abs(t) < 1e-6 or any(
                other != index and abs(u - t) <= 1e-9 * (abs(t) + abs(u)) for u, other in found)
            value = exact_t(self.tris[index], o[r], d[r]) if close else t
            if value is not None and value > 0:
                kept.append((value, close, index))
        kept.sort(key=lambda x: (x[0], x[2]))  # Fraction and float compare exactly
        return kept

    def closest(self, o, d):
        """(nearest triangle index per ray or -1, list of the indices tied at that distance)."""
        hits = self._per_ray_hits(o, d)
        best = np.full(len(o), -1)
        tied = [[] for _ in range(len(o))]
        for r, found in enumerate(hits):
            if not found:
                continue
            kept = self._order(r, o, d, found)
            if not kept:
                continue
            t0, exact0, _ = kept[0]
            same = [index for t, exact, index in kept if exact and exact0 and t == t0] or [kept[0][2]]
            best[r] = min(same)  # equally near: the first in file order
            tied[r] = sorted(same)
        return best, tied

    def occluded(self, o, d, tmax):
        """Whether each ray hits a triangle at 0 < t < tmax (exact near both ends)."""
        hits = self._per_ray_hits(o, d)
        blocked = np.zeros(len(o), dtype=bool)
        for r, found in enumerate(hits):
            for t, index in found:
                if np.isfinite(t) and 1e-6 < t and t < tmax[r] * (1 - 1e-9):
                    blocked[r] = True
                    break
                if not np.isfinite(t) or abs(t) <= 1e-6 or abs(t - tmax[r]) <= 1e-9 * tmax[r]:
                    exact = exact_t(self.tris[index], o[r], d[r])
                    if exact is not None and 0 < exact < Fraction(tmax[r]):
                        blocked[r] = True
                        break
        return blocked


def _scene_rays(path):
    """The parsed scene, its triangles, their materials and the primary rays, all in the
    native tracer's double arithmetic (tests/reference_tracer.py repeats it bit for bit)."""
    import reference_tracer as ref

    scene = ref.parse(path)
    verts = np.array(scene.vertices, dtype=np.float64).reshape(-1, 3)
    tris, mats = [], []
    for p in scene.prims:
        if p[0] != "tri":
            raise ValueError(f"{path}: the oracle takes triangles only")
        tris.append(tuple(verts[i - 1] for i in p[2]))
        mats.append(p[1])
    o, d = ref.primary_rays(scene)
    return scene, tris, mats, o, d


def _hit_point(tri, o, d):
    """p = o + t d and the normal at a hit, as native computes them (Moller-Trumbore's t)."""
    import reference_tracer as ref

    v0, v1, v2 = tri
    e1, e2 = v1 - v0, v2 - v0
    t = ref.dot(e2, ref.cross(o - v0, e1)) / ref.dot(e1, ref.cross(d, e2))
    return o + d * t[:, None], ref.normalize(ref.cross(e1, e2))


def expected_colours(path):
    """For each pixel of a triangle-only torture scene, the set of 8-bit colours an exact
    tracer may give it, from the oracle: the colour of the nearest triangle's material (of every
    triangle tied with it, on an exact tie). Scenes are flat (ambient light only: a material's
    colour is its ka) except that a mirror (km = 1, nothing else) shows what its reflected ray
    hits (one bounce), and a scene with one light is checked for shadows only: an occluded pixel
    has its ambient colour, a lit one any colour no pixel could have unlit. Returns (a set of
    colour tuples and/or LIT per pixel, row by row; the scene)."""
    import reference_tracer as ref

    scene, tris, mats, o, d = _scene_rays(path)
    oracle = Oracle(tris)
    best, tied = oracle.closest(o, d)
    background = tuple(int(c) for c in ref.to_8bit(scene.background))

    def flat(index):
        m = scene.materials[mats[index]]
        return tuple(int(c) for c in ref.to_8bit(m["ka"] * scene.ambient))

    flat_of = [flat(k) for k in range(len(tris))]
    is_mirror = [bool((scene.materials[m]["km"] != 0).any()) and scene.max_depth > 0 for m in mats]
    allowed = [{background} if b < 0 else set() for b in best]
    # Every tied triangle is a possible answer; a mirror's answer is what its reflected ray
    # (from that triangle's own hit point) sees, a lit scene's is lit or in shadow.
    rows_of = {}  # triangle -> the rays it is (one of) the nearest for
    for r, found in enumerate(tied):
        for index in found:
            rows_of.setdefault(index, []).append(r)
    for index, rows in sorted(rows_of.items()):
        rows = np.array(rows, dtype=int)
        p, n = _hit_point(tris[index], o[rows], d[rows])
        if is_mirror[index]:
            dd = d[rows]
            r = dd - n * (2 * ref.dot(dd, n))[:, None]
            rb, rt = oracle.closest(p + r * scene.epsilon, r)
            for k, row in enumerate(rows):
                allowed[row] |= {background} if rb[k] < 0 else {flat_of[j] for j in rt[k]}
        elif scene.lights:
            (position, _), = scene.lights
            to_light = position - p
            dist = np.sqrt(ref.dot(to_light, to_light))
            l = to_light / dist[:, None]
            blocked = oracle.occluded(p + l * scene.epsilon, l, dist)
            for k, row in enumerate(rows):
                allowed[row].add(flat_of[index] if blocked[k] else LIT)
        else:
            for row in rows:
                allowed[row].add(flat_of[index])
    return allowed, scene


LIT = "lit"  # in an allowed set: any colour but an ambient-only one


def off_pixels(image, allowed):
    """The (row, column) of every pixel of ``image`` (H x W x 3 uint8) outside ``allowed``."""
    h, w, _ = image.shape
    flat = image.reshape(-1, 3)
    unlit = {c for ok in allowed for c in ok if c != LIT}  # colours no lit pixel has
    off = []
    for k, ok in enumerate(allowed):
        c = tuple(int(x) for x in flat[k])
        if c not in ok and not (LIT in ok and c not in unlit):
            off.append(divmod(k, w))
    return off
