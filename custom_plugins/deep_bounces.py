"""Native's mirror bounces from the second on: the chains of rays refine's re-trace forces.

The kernel records what every bounce hit (``Hits.deep``: per pixel and bounce 2..D the hit's
id, NONE where no ray was cast). Bounce k is decided again, as native decides it, for the
pixels whose k-th hit differs from a 4-neighbour's (of those, the rays deep_edges cannot call
surely decided), and for every pixel whose chain of rays native bends elsewhere at an earlier
bounce. Native's k-th ray is built on the host from
native's own chain: the primary ray, then at each bounce native's t on the hit primitive
(decided, else float32's), n, r = d - 2 (d.n) n, origin p + r*eps. Its candidates are what the
pixel's and its neighbours' k-th rays hit, and what float32 finds along native's ray itself
(host_tests.decide_rays). Where epsilon is rounding (formulas.self_test_unsure) a reflected ray
starts on its own surface and native's test of that surface is rounding too: every mirror
pixel's chain is decided, that surface among the candidates. A pixel whose chain changes is
traced again with native's ray forced at every bounce (retrace), each cast from just before
native's hit, nudged into it (``nudged``).
"""

import numpy as np

from . import index_sets
from .geometry import _dot, native_normals, native_rays
from .host_tests import (_around, _decide_rays, _moller_trumbore, boundary_pixels, first_hits,
                         recast_offset, sphere_t)

# How far before the native hit point a re-traced ray starts, and how far it is moved into
# the chosen primitive, relative to the hit point's distance (far above float32's 6e-8,
# far below anything a pixel shows).
START_BEFORE = 1e-3
NUDGE_INTO = 1e-5
# A hit nearer than this share of its coordinates (epsilon 0: at t ~ 1e-15) is cast again as if
# this far (START_BEFORE of it: 1e-5 of the coordinates, some 170 float32 roundings).
SELF_HIT_BACK = 1e-2
NO_RAY = -2  # (a file index of a bounce: -1 a miss, NO_RAY no ray cast)
UNDECIDED = -3


def nudged(geometry, o, d, prims, t_hit):
    """Where to cast ``prims`` (file indices) again along o + t*d (the file's coordinates) so
    that float32 hits them near t = ``t_hit``: just before, moved across the ray into them (in
    the scene's coordinates); scaled by the hit's distance, or by SELF_HIT_BACK of the point's
    coordinates where it is nearer (a ray hitting the surface it leaves, or the triangle across
    its edge, at t ~ 1e-15 when epsilon is 0: float32 must see the way)."""
    kind, a, b, c = geometry.prims(prims)
    p = o + d * t_hit[:, None]
    inner = np.where((kind == 0)[:, None], (a + b + c) / 3.0, a)
    dist = np.sqrt(_dot(p - o, p - o))[:, None]
    dist = np.maximum(dist, SELF_HIT_BACK * np.abs(p - geometry.shift).max(axis=1, keepdims=True))
    towards = inner - p
    towards -= d * _dot(towards, d)[:, None]  # across the ray only
    length = np.sqrt(_dot(towards, towards))[:, None]
    towards = np.where(length > 0, towards / np.where(length > 0, length, 1.0), 0.0)
    return p + towards * (NUDGE_INTO * dist) - d * (START_BEFORE * dist) - geometry.shift


def reflect(geometry, o, d, prims):
    """Native's hit of ``prims`` along o + t*d and its reflected ray: (t, origin, r)."""
    kind, a, b, c = geometry.prims(prims)
    tri = kind == 0
    t = np.where(tri, _moller_trumbore(o, d, a, b, c)[1], sphere_t(o, d, a, b[:, 0]))
    p = o + d * t[:, None]
    n = native_normals(kind, a, b, c, p)
    r = d - n * (2 * _dot(d, n))[:, None]
    return t, p + r * geometry.epsilon, r


class Decided:
    """Native's answers at some pixels (UNDECIDED at every other), kept sparse: sorted
    ``pixels`` and their ``values`` (a fresh full-image array is megabytes of page faults,
    about 2 ms each on this machine, for the handful of pixels decided)."""

    def __init__(self):
        self.pixels, self.values = np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)

    def __getitem__(self, px):
        if not len(self.pixels):
            return np.full(np.shape(px), UNDECIDED, dtype=np.int64)
        at = np.minimum(np.searchsorted(self.pixels, px), len(self.pixels) - 1)
        return np.where(self.pixels[at] == px, self.values[at], UNDECIDED)

    def __setitem__(self, px, values):
        px = np.asarray(px, dtype=np.int64).ravel()
        values = np.broadcast_to(np.asarray(values, dtype=np.int64), px.shape)
        kept = ~index_sets.member(self.pixels, px)
        pixels = np.concatenate([self.pixels[kept], px])
        values = np.concatenate([self.values[kept], values])
        self.pixels, first = np.unique(pixels, return_index=True)
        self.values = values[first]


class Bounces:
    """Every bounce's hit per pixel (file indices; -1 a miss, NO_RAY none cast): float32's as
    recorded (``recorded[k]``, k = 1..D) with native's where decided (``decided[k]``)."""

    def __init__(self, tables, first, deep, depth):
        self.tables, self.depth = tables, depth
        self.raw = {1: first}  # the recorded ids (Tables.hit_id), looked up where needed
        for k in range(2, depth + 1):
            self.raw[k] = deep[k - 2::depth - 1]
        self.decided = {k: Decided() for k in self.raw}

    def recorded(self, k, px):
        ids = self.raw[k][px]
        files = self.tables.file_np[np.minimum(ids, self.tables.count)]
        return np.where(ids == 0xFFFFFFFF, NO_RAY, files)

    def at(self, k, px):
        decided = self.decided[k][px]
        return np.where(decided != UNDECIDED, decided, self.recorded(k, px))

    def changed(self, k, px):
        decided = self.decided[k][px]
        return (decided != UNDECIDED) & (decided != self.recorded(k, px))

    def has_ray(self, px, primary):
        """Whether native casts a first reflected ray at ``px`` (primary hits ``primary``)."""
        return (primary >= 0) & self.tables.mirror_file[np.maximum(primary, 0)]

    def chain(self, geometry, px, primary, upto):
        """Native's rays of ``px`` (primary hits ``primary``) for bounces 1..upto: per bounce
        (has a ray, origin, direction, hit, its t)."""
        o, d = native_rays(geometry.camera, px)
        h = primary.astype(np.int64)
        out = []
        for k in range(1, upto + 1):
            has = self.has_ray(px, h)
            t = np.zeros(len(px))
            origin, r = np.zeros((len(px), 3)), np.zeros((len(px), 3))
            if has.any():
                _, origin[has], r[has] = reflect(geometry, o[has], d[has], h[has])
            h = np.where(has, self.at(k, px), NO_RAY)
            h = np.where(has & (h == NO_RAY), -1, h)  # (native casts one: no record, a miss)
            hit = h >= 0
            if hit.any():
                kind, a, b, c = geometry.prims(h[hit])
                t[hit] = np.where(kind == 0, _moller_trumbore(origin[hit], r[hit], a, b, c)[1],
                                  sphere_t(origin[hit], r[hit], a, b[:, 0]))
            out.append((has, origin, r, h, t))
            o, d = origin, r
        return out


def decide(geometry, scene, bounces, hits_at, moved, width, height, unsure=None):
    """Every bounce decided as native decides it (``bounces.decided``) where it may differ:
    at a boundary of that bounce's hits (of those, ``unsure[k]``: deep_edges.select's, the
    rays it cannot call surely decided), and wherever native's chain is another than
    float32's (from ``moved`` on: the pixels whose primary hit native changed); where epsilon
    is rounding, at every mirror pixel. Returns the pixels whose chain of rays changed (numpy
    flat indices)."""
    changed = index_sets.unique(moved)  # (sorted pixels: a full-image mask is page faults)
    # where epsilon is rounding, a reflected ray may hit the surface it leaves (formulas):
    # every mirror pixel's chain is decided, that surface a candidate too
    own_surface = geometry.self_test_unsure
    if own_surface:
        every = np.arange(width * height)
        mirrors = every[bounces.has_ray(every, hits_at(every))]
    for k in range(1, bounces.depth + 1):
        if own_surface:
            px = mirrors
        elif k == 1:  # (watertight decided the first bounce's boundaries; here: moved chains)
            first = bounces.decided[1].pixels
            px = index_sets.difference(changed, first)
            changed = index_sets.union(changed, first[bounces.changed(1, first)])
        elif unsure is not None:
            px = unsure.get(k, moved[:0])
        else:
            raw = bounces.raw[k]
            boundary = boundary_pixels(raw, width, height)
            px = boundary[raw[boundary] != 0xFFFFFFFF]
        if k > 1:  # every chain native bends is decided too
            px = index_sets.union(px, changed)
        px = px[hits_at(px) >= 0]
        if not len(px):
            continue
        chain = bounces.chain(geometry, px, hits_at(px), k)
        has, origin, r, _, _ = chain[-1]
        leaves = chain[-2][3] if k > 1 else hits_at(px)  # (the surface the k-th ray leaves)
        bounces.decided[k][px[~has]] = NO_RAY  # native casts no k-th ray there
        px, origin, r, leaves = px[has], origin[has], r[has], leaves[has]
        nb = bounces.at(k, _around(px, width, height))
        nb = np.where(nb == NO_RAY, nb[:, :1], nb)  # (no ray: no say)
        if not len(px):
            continue
        # float32's cast off the surface the ray leaves, as a candidate (where epsilon is
        # rounding float32 sees that surface first); the surface itself is one too
        beyond = recast_offset(geometry, leaves, origin, r) - geometry.epsilon  # (past origin)
        start = origin + r * beyond[:, None]
        cast = first_hits(geometry, scene, start - geometry.shift, r)
        own = np.where(nb[:, 0] < 0, cast, nb[:, 0])
        hits = np.concatenate([own[:, None], nb[:, 1:], cast[:, None]], axis=1)
        chosen, _, _ = _decide_rays(geometry, scene, (origin, r), hits,
                                    leaves if own_surface else None)
        bounces.decided[k][px] = chosen
        changed = index_sets.union(changed, px[bounces.changed(k, px)])
    return changed
