"""Native's shadow rays, decided where the kernel's float32 answer may not be native's: at
the primary hit and at every mirror bounce's hit (watertight.refine calls these).

The ray is native's: p = o + t*d on native's ray (the primary ray, or a reflected ray of
native's chain from native's primary hit), origin p + l*eps, blocked by a hit at
0 < t < |L - p|. Its candidates are what Embree's shadow rays of the pixel and its 8
neighbours hit first, cast again from native's points, decided as the primary rays are
(host_tests); where epsilon is rounding (formulas.self_test_unsure) the ray's own surface is
one too.
"""

import numpy as np

from . import index_sets, lights_on_surfaces, near_edges
from .formulas import LIGHTS_PER_WORD
from .geometry import _cross, _dot, native_rays
from .host_tests import (_around, _decide_rays, _moller_trumbore, boundary_pixels, first_hits,
                         recast_offset, sphere_t)


def primary_points(geometry, hits_at):
    """(the file index a pixel's primary ray hits, -1 none; native's (t, p) on it)."""
    def points(px, prims):
        o, d = native_rays(geometry.camera, px)
        kind, a, b, c = geometry.prims(prims)
        t = np.where(kind == 0, _moller_trumbore(o, d, a, b, c)[1], sphere_t(o, d, a, b[:, 0]))
        return t, o + d * t[:, None]

    return hits_at, points


def bounce_points(geometry, bounces, hits_at, bounce):
    """The same for a mirror bounce's hit (1: the first): native's ray of that bounce along
    native's chain from native's primary hit, and native's t on the bounce's hit (decided, else
    float32's)."""
    def chain(px):
        return bounces.chain(geometry, px, hits_at(px), bounce)[-1]

    def prim_at(px):
        has, _, _, h, _ = chain(px)
        return np.where(has & (h >= 0), h, -1)

    def points(px, prims):
        _, origin, r, _, t = chain(px)
        return t, origin + r * t[:, None]

    return prim_at, points


def decide(geometry, scene, blocked, edges, hits_at, extra, width, height, leaves=None):
    """Native's shadow rays, per light, for ``edges`` (that light's selected pixels; the
    kernel's answers: ``blocked``, indexed by pixels), and for every light for ``extra``:
    (pixels, the file index of the hit they leave, its native t, (L, K) whether each light's
    shadow ray is blocked). ``leaves``: (file index at pixels, native's (t, p) there) of the
    hit the rays leave, the primary hit's by default (primary_points). The ray is native's:
    p = o + t*d on native's ray, origin p + l*eps, blocked by a hit at 0 < t < |L - p|; its
    candidates are what Embree's shadow rays of the pixel and its 8 neighbours hit first (cast
    again with ray_intersect), decided as the primary rays are."""
    prim_at, points = leaves or primary_points(geometry, hits_at)
    pixels = index_sets.unique(np.concatenate(edges + [extra]))
    if len(pixels):  # (none: the usual case at a bounce, where native's chain costs 0.3 ms)
        pixels = pixels[prim_at(pixels) >= 0]
    decided = np.zeros((len(blocked), len(pixels)), dtype=bool)
    if not len(pixels):
        return pixels, pixels, np.zeros(0), decided
    around = _around(pixels, width, height, diagonal=True)  # (a shadow's corner: a diagonal)
    ring = index_sets.unique(around)
    ring_prim = prim_at(ring)  # (once: at a bounce, each call builds native's chain again)
    ring, ring_prim = ring[ring_prim >= 0], ring_prim[ring_prim >= 0]
    slot = np.minimum(np.searchsorted(ring, around), len(ring) - 1)
    present = ring[slot] == around
    row = slot[:, 0]
    # native's hit points where a shadow ray is cast: the pixels and their blocked neighbours
    need = np.zeros(len(ring), dtype=bool)
    need[row] = True  # (every decided ray starts there)
    for b in blocked:
        need |= b[ring]
    need = np.flatnonzero(need)
    t = np.zeros(len(ring))
    p = np.zeros((len(ring), 3))
    t[need], p[need] = points(ring[need], ring_prim[need])
    # all lights at once (one re-cast, one decision): per light its rows of the ring
    L, R = len(geometry.lights), len(ring)
    dist = np.full((L, R), np.inf)
    l = np.zeros((L, R, 3))
    cast_all, mine_all = np.zeros((L, R), dtype=bool), []
    for k, light in enumerate(geometry.lights):
        # this light's edge pixels (and ``extra``) are decided, the rest keep the kernel's
        # answer; only their own and their blocked neighbours' rays can name an occluder
        mine = index_sets.member(pixels, np.concatenate([edges[k], extra]))
        mine_all.append(mine)
        decided[k] = blocked[k][pixels]
        cast = blocked[k][ring]  # (a ray the kernel found unblocked names no occluder)
        cast[row[mine & index_sets.member(pixels, extra)]] = True  # (a moved hit: a new shadow ray)
        rays = cast.copy()
        rays[row[mine]] = True
        cast_all[k] = cast & mine.any()
        rays = np.flatnonzero(rays)
        to_light = light - p[rays]
        dist[k, rays] = np.sqrt(_dot(to_light, to_light))
        with np.errstate(divide="ignore", invalid="ignore"):  # (a light at p: NaN, as native's)
            l[k, rays] = to_light / dist[k, rays, None]
    if not any(m.any() for m in mine_all):
        return pixels, ring_prim[row], t[row], decided
    origin = p[None] + l * geometry.epsilon
    # the re-cast starts off the surface (only the candidates come from it; the decision is
    # native's ray)
    offsets = np.zeros((L, R))
    offsets[:, need] = recast_offset(geometry, ring_prim[need], p[need], l[:, need])
    cast = np.flatnonzero(cast_all.ravel())
    offset = offsets.ravel()[cast]
    ray_l = l.reshape(-1, 3)[cast]
    start = p[np.tile(np.arange(R), L)[cast]] + ray_l * offset[:, None] - geometry.shift
    reach = dist.ravel()[cast] - (offset - geometry.epsilon)
    found = first_hits(geometry, scene, start, ray_l, reach)
    occluder = np.full(L * R, -1, dtype=np.int64)
    occluder[cast] = found
    occluder = occluder.reshape(L, R)
    ray_o, ray_d, ray_hits, ray_dist, leaving, skipped = [], [], [], [], [], []
    # a light's own surfaces are every ray's candidates (no re-cast names them at the light),
    # and, for a ray leaving a triangle whose plane holds the light, what touches that plane
    # between it and the light (LightSurfaces.plane_candidates)
    lights = lights_on_surfaces.of(geometry.tables)
    at_lights, planes = lights.at_lights(), lights.in_light_planes()
    extra = [np.zeros(0, dtype=np.int64) if not len(planes[k]) or not
             index_sets.member(ring_prim[row[mine]], planes[k]).any()
             else lights.plane_candidates(k) for k, mine in enumerate(mine_all)]
    widest = max(len(s) + len(x) for s, x in zip(at_lights, extra))
    for k, mine in enumerate(mine_all):
        r = row[mine]
        candidates = np.where(present[mine], occluder[k][slot[mine]], occluder[k][r][:, None])  # (no hit: no say)
        surfaces = np.repeat(candidates[:, :1], widest, axis=1)  # (padded with the ray's own)
        surfaces[:, :len(at_lights[k])] = at_lights[k]
        along = index_sets.member(ring_prim[r], planes[k]) if len(extra[k]) else None
        if along is not None:
            surfaces[along, len(at_lights[k]):len(at_lights[k]) + len(extra[k])] = extra[k]
        ray_hits.append(np.concatenate([candidates, surfaces], axis=1))
        ray_o.append(origin[k][r]), ray_d.append(l[k][r]), ray_dist.append(dist[k][r])
        leaving.append(ring_prim[r])
        skipped.append(offsets[k][r] - geometry.epsilon)
    # where epsilon is rounding the surface the ray leaves is a candidate (no re-cast names it)
    leaving = np.concatenate(leaving) if geometry.self_test_unsure else None
    rays = np.concatenate(ray_o), np.concatenate(ray_d)
    ray_hits, ray_dist = np.concatenate(ray_hits), np.concatenate(ray_dist)
    chosen, nearest, kept = _decide_rays(geometry, scene, rays, ray_hits, leaving,
                                         np.concatenate(skipped))
    kept[kept] = _before_the_light(geometry, [x[kept] for x in rays], ray_hits[kept, :9],
                                   ray_dist[kept] - geometry.epsilon)
    answer = kept | ((chosen >= 0) & (nearest < ray_dist))
    at = np.cumsum([0] + [int(m.sum()) for m in mine_all])
    for k, mine in enumerate(mine_all):
        decided[k, mine] = answer[at[k]:at[k + 1]]
    return pixels, ring_prim[row], t[row], decided


def decide_bounce(geometry, scene, words, bounces, bounce, hits_at, extra, width, height,
                  selected=None):
    """Native's shadow rays at a mirror bounce's hit (decide from bounce_points; ``words``: the
    kernel's shadow words there, per pixel): for the mirror pixels at the edge of a light's
    shadow there (one other than an 8-neighbour's, where the light matters; of those,
    ``selected[k]``: near_edges.select's; every pixel where the light matters where the ray's
    own surface is rounding, formulas) and for ``extra``: (pixels, (L, K) whether each is
    blocked), only where that differs from the kernel's answer or the pixel is in ``extra``;
    and how many pixels were decided."""
    blocked, edges = [], []
    at_lights = lights_on_surfaces.of(geometry.tables).at_lights()
    for k in range(len(geometry.lights)):
        b = near_edges.Bit(words[k // LIGHTS_PER_WORD], k % LIGHTS_PER_WORD)
        matters = near_edges.Bit(words[k // LIGHTS_PER_WORD], LIGHTS_PER_WORD + k % LIGHTS_PER_WORD)
        if geometry.self_test_unsure or len(at_lights[k]):
            edge = np.flatnonzero(matters[:])
        elif selected is not None:  # (near_edges.select's: those it cannot call surely decided)
            edge = selected[k]
        else:
            edge = boundary_pixels(b[:].view(np.uint8), width, height, diagonal=True)
        blocked.append(b)
        edges.append(edge[matters[edge]])
    leaves = bounce_points(geometry, bounces, hits_at, bounce)
    pixels, _, _, decided = decide(geometry, scene, blocked, edges, hits_at, extra, width,
                                   height, leaves)
    changed = index_sets.member(pixels, extra)
    for light, was in zip(decided, blocked):
        changed |= light != was[pixels]
    return pixels[changed], decided[:, changed], len(pixels)


def bounce_answers(geometry, scene, words, bounces, bounce, hits_at, pixels, width, height):
    """Native's shadow rays at mirror bounce ``bounce``'s hit of ``pixels`` alone (as
    decide_bounce decides its ``extra``): (those with a hit there, (L, K) whether each light is
    blocked)."""
    blocked = [near_edges.Bit(words[k // LIGHTS_PER_WORD], k % LIGHTS_PER_WORD)
               for k in range(len(geometry.lights))]
    none = [pixels[:0]] * len(blocked)
    found, _, _, decided = decide(geometry, scene, blocked, none, hits_at, pixels, width, height,
                                  bounce_points(geometry, bounces, hits_at, bounce))
    return found, decided


def at_a_light(geometry, pixels, t):
    """Whether native's primary hit of each of ``pixels`` (at native's ``t``) is exactly a
    light's position: native's shading there is 0/0, NaN, and only native's own point shows
    it (the re-trace shades there)."""
    o, d = native_rays(geometry.camera, pixels)
    p = o + d * t[:, None]
    return np.any([(p == light).all(axis=1) for light in geometry.lights], axis=0)


def _before_the_light(geometry, rays, hits, light_t):
    """Whether every one of each ray's re-cast candidates (``hits``, (K, 9) file indices or
    -1: what float32's rays of the pixel and its neighbours named, not the light's surfaces)
    lies before the light (at ``light_t`` along the ray): a triangle's plane or a sphere
    there. Float32's rays to a light on a surface meet that surface at the light by rounding,
    which names no occluder: a neighbour whose ray did reached the light, as one that missed
    would have (native may miss where a neighbour missed)."""
    rows, cols = np.nonzero(hits >= 0)
    if not len(rows):
        return np.zeros(len(hits), dtype=bool)
    o, d = (x[rows] for x in rays)
    reach = light_t[rows]
    kind, a, b, c = geometry.prims(hits[rows, cols])
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(kind == 0, _moller_trumbore(o, d, a, b, c)[1], sphere_t(o, d, a, b[:, 0]))
        # a plane that holds the whole ray (a light in a floor's plane) has no t to tell: native's
        # own test of it decided already
        n = _cross(b - a, c - a)
        n = n / np.sqrt(_dot(n, n))[:, None]
        tol = 1e-9 * reach
        along = (kind == 0) & (np.abs(_dot(n, o - a)) <= tol) \
            & (np.abs(_dot(n, o + d * reach[:, None] - a)) <= tol)
    before = (t > 0) & (t < reach * (1 - 1e-9)) & ~along
    named = np.bincount(rows, minlength=len(hits))
    return (named > 0) & (np.bincount(rows[before], minlength=len(hits)) == named)
