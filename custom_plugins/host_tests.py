"""Native's tests on the host (numpy, float64), exactly as native/bvh.h does them: the sheared
edge functions (formulas) with exact signs in integers below their rounding bound, Moller-Trumbore's
t on the file-order vertices, the smaller positive sphere root; and the decision among a ray's
candidates (nearest t, ties to the first primitive in the file), with the fans and what lies
behind an edge joining in. watertight.refine decides the rays near_edges hands it with these.
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from . import coplanar, index_sets
from .formulas import (EDGES, EDGE_ROUNDING, beside, edge_function, ray_offset, sheared,
                       sphere_roots)
from .geometry import _cross, _dot, native_normals, native_rays, native_rays_at
from .kernel_cuts import aligned


def exact_edge_signs(p, q, o, d):
    """The exact signs of d.((p - o) x (q - o)) for rows of (N, 3) doubles, in integers (numpy
    object arrays of Python ints): per row, d over its own smallest power of two and p, q, o
    over theirs: a positive scale changes no sign, and the integers stay a few words long."""
    (p, q, o), (d,) = _integers(p, q, o), _integers(d)
    a, b = p - o, q - o
    value = (d[:, 0] * (a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1])
             + d[:, 1] * (a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2])
             + d[:, 2] * (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]))
    return (value > 0).astype(np.int64) - (value < 0).astype(np.int64)


def _integers(*vectors):
    """``vectors`` ((N, 3) doubles each) as exact integers (object arrays): each double is a
    53-bit integer times a power of two, here over the row's smallest power among them all."""
    mantissa, exponent = np.frexp(np.stack(vectors))  # (V, N, 3): mantissa in [0.5, 1)
    whole = (mantissa * 2.0 ** 53).astype(np.int64)
    exponent = np.where(whole != 0, exponent, np.iinfo(np.int32).max)
    low = exponent.min(axis=(0, 2), keepdims=True)
    shift = np.where(whole != 0, exponent - low, 0)
    return list(whole.astype(object) << shift.astype(object))


def triangle_t(o, d, a, b, c, plane=False):
    """native/bvh.h's intersect_triangle for pairs of rays and triangles ((N, 3) each): t, or
    -1 where missed (``plane``: also the t of the triangle's plane where the ray passes within
    rounding of one of its edges, else -1)."""
    ad = np.abs(d)
    kz = np.where(ad[:, 0] >= ad[:, 1], np.where(ad[:, 0] >= ad[:, 2], 0, 2),
                  np.where(ad[:, 1] >= ad[:, 2], 1, 2))
    kx, ky = (kz + 1) % 3, (kz + 2) % 3
    rows = np.arange(len(d))
    swap = d[rows, kz] < 0
    kx, ky = np.where(swap, ky, kx), np.where(swap, kx, ky)
    sx, sy = d[rows, kx] / d[rows, kz], d[rows, ky] / d[rows, kz]

    def project(v):
        return sheared(v[rows, kz] - o[rows, kz], v[rows, kx] - o[rows, kx],
                       v[rows, ky] - o[rows, ky], sx, sy, np.abs)

    verts = (a, b, c)
    proj = [project(v) for v in verts]
    signs, close = [], []
    for i, j in EDGES:
        e, size = edge_function(proj[i], proj[j])
        bound = EDGE_ROUNDING * size
        signs.append(np.where(e > bound, 1, np.where(e < -bound, -1, 0)))
        close.append(np.abs(e) <= 1e6 * bound)
    # within 1e6 roundings of an edge itself (not of its line beyond the triangle): close to
    # that edge's line, and on the inner side of the other two
    near = np.zeros(len(d), dtype=bool)
    for k in range(3):
        u, v = signs[(k + 1) % 3], signs[(k + 2) % 3]
        near |= close[k] & (u * v >= 0)
    sure = np.stack(signs)
    # a ray of NaN (a shadow ray to a light at its very origin) misses every box of native's BVH
    finite = np.isfinite(o).all(axis=1) & np.isfinite(d).all(axis=1)
    undecided = ~((sure > 0).any(axis=0) & (sure < 0).any(axis=0)) & finite
    for k, (i, j) in enumerate(EDGES):
        tie = np.flatnonzero((signs[k] == 0) & undecided)
        if len(tie):
            signs[k][tie] = exact_edge_signs(verts[j][tie], verts[i][tie], o[tie], d[tie])
    sw, su, sv = signs
    inside = ((sw >= 0) & (su >= 0) & (sv >= 0)) | ((sw <= 0) & (su <= 0) & (sv <= 0))
    inside &= ((sw != 0) | (su != 0) | (sv != 0)) & finite
    det, t = _moller_trumbore(o, d, a, b, c)
    if plane:
        return np.where(inside & (det != 0) & (t > 0), t, -1.0), np.where((det != 0) & near, t, -1.0)
    return np.where(inside & (det != 0) & (t > 0), t, -1.0)


def _moller_trumbore(o, d, a, b, c):
    """(det, t) of Moller-Trumbore on the file-order vertices: native's t of a triangle hit."""
    e1, e2 = b - a, c - a
    with np.errstate(divide="ignore", invalid="ignore"):
        det = _dot(e1, _cross(d, e2))
        return det, _dot(e2, _cross(o - a, e1)) / det


def sphere_t(o, d, centre, radius):
    """native/bvh.h's intersect_sphere for pairs of rays and spheres: t, or -1."""
    t1, t2, disc, _, _, _ = sphere_roots(_dot, np.sqrt, np.maximum, o, d, centre, radius)
    t = np.where(t1 > 0, t1, t2)
    return np.where((disc >= 0) & (t > 0), t, -1.0)


def first_hits(geometry, scene, start, direction, reach=None):
    """The file index (-1: a miss) of what float32 rays from ``start`` (the scene's coordinates)
    along ``direction`` ((N, 3) numpy) meet first, within ``reach`` (N,) where given."""
    if not len(start):  # (Dr.Jit has no array of no rays to cast)
        return np.zeros(0, dtype=np.int64)
    # (a reach always, infinite where none is given: one compiled kernel for every re-cast)
    reach = np.full(len(start), np.inf) if reach is None else reach
    si = scene.ray_intersect(mi.Ray3f(vectors(mi.Point3f, start), vectors(mi.Vector3f, direction),
                                      mi.Float(aligned(reach, np.float32)),
                                      0.0, mi.Color0f()),
                             ray_flags=mi.RayFlags.Minimal, coherent=False)
    tables = geometry.tables
    ids = np.asarray(tables.hit_id(si.shape, si.prim_index, si.is_valid()))
    return tables.file_np[np.minimum(ids, tables.count)].astype(np.int64)


# A point this close to an edge's line, relative to its coordinates, may round to the other side
# of it (native's points are o + t*d in double: a few 1e-16 off the surface).
ON_EDGE = 1e-9


def recast_offset(geometry, prims, p, direction):
    """How far from native's point ``p`` on ``prims`` (file indices) a float32 re-cast along
    ``direction`` starts, as the kernel's rays do (formulas.ray_offset): at least a few float32
    roundings of p and of the primitive off the surface, else float32 sees the surface itself
    first and names nothing behind it. ``direction`` may hold several per point ((L, N, 3))."""
    kind, a, b, c = geometry.prims(prims)
    tri = kind == 0
    n = native_normals(kind, a, b, c, p)
    largest = lambda v: np.abs(v - geometry.shift).max(axis=-1)
    scale = np.where(tri, np.maximum(np.maximum(largest(a), largest(b)), largest(c)),
                     largest(a) + b[:, 0])
    return ray_offset(np.maximum, geometry.epsilon, largest(p), scale,
                      np.abs(_dot(n, direction)))


def vectors(cls, xyz):
    """A Dr.Jit 3-vector of type ``cls`` from (N, 3) numpy, one contiguous array a component:
    a 2-D array is read by a gather with N as a literal, a kernel for every ray count."""
    single = cls in (mi.Point3f, mi.Vector3f)
    return cls(*(dr.value_t(cls)(aligned(xyz[:, k], np.float32 if single else np.float64))
                 for k in range(3)))


def boundary_pixels(shape_ids, width, height, diagonal=False):
    """Flat indices of the pixels whose primary hit is another shape than a 4-neighbour's
    (``shape_ids``: numpy, one per pixel; ``diagonal``: or than a diagonal neighbour's)."""
    ids = shape_ids.reshape(height, width)
    edge = np.zeros(ids.shape, dtype=bool)
    dx, dy = ids[:, 1:] != ids[:, :-1], ids[1:, :] != ids[:-1, :]
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    if diagonal:
        d1, d2 = ids[1:, 1:] != ids[:-1, :-1], ids[1:, :-1] != ids[:-1, 1:]
        edge[1:, 1:] |= d1
        edge[:-1, :-1] |= d1
        edge[1:, :-1] |= d2
        edge[:-1, 1:] |= d2
    return np.flatnonzero(edge.ravel())


def _decide(geometry, rays, pair_pixel, pair_prim):
    """Native's nearest primitive per ray (``rays``: origins, directions, (K, 3) each) among
    its candidate pairs (ray slot, file index): (chosen or -1, its t, (the slots and plane t of
    the triangles whose edge the ray passes within rounding of, in front of the answer or the
    answer itself))."""
    chosen = np.full(len(rays[0]), -1, dtype=np.int64)
    best_t = np.full(len(rays[0]), np.inf)
    if not len(pair_prim):
        return chosen, best_t, (pair_pixel, np.zeros(0))
    o, d = rays[0][pair_pixel], rays[1][pair_pixel]
    kind, a, b, c = geometry.prims(pair_prim)
    t = np.full(len(pair_prim), -1.0)
    plane = np.full(len(pair_prim), -1.0)
    tri, sph = kind == 0, kind == 1
    if tri.any():
        t[tri], plane[tri] = triangle_t(o[tri], d[tri], a[tri], b[tri], c[tri], plane=True)
    if sph.any():
        t[sph] = sphere_t(o[sph], d[sph], a[sph], b[sph, 0])
    # nearest t; equally near: the first primitive in the file (the smallest index)
    t = np.where(t > 0, t, np.inf)
    order = np.lexsort((pair_prim, t, pair_pixel))
    first = np.ones(len(order), dtype=bool)
    first[1:] = pair_pixel[order][1:] != pair_pixel[order][:-1]
    win = order[first]
    hit = np.isfinite(t[win])
    chosen[pair_pixel[win[hit]]] = pair_prim[win[hit]]
    best_t[pair_pixel[win[hit]]] = t[win[hit]]
    front = tri & (plane > 0) & (plane <= best_t[pair_pixel])
    return chosen, best_t, (pair_pixel[front], plane[front])


def _pairs(slots, prims):
    """Unique (slot, primitive) pairs of two flat arrays, misses (-1) dropped."""
    keep = prims >= 0
    span = int(prims.max()) + 1 if keep.any() else 1
    key = index_sets.unique(slots[keep].astype(np.int64) * span + prims[keep])
    return key // span, key % span


# (column, row) steps to a pixel's neighbours: itself, its 4, then the 4 diagonal ones
OFFSETS = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1))


def _around(pixels, width, height, diagonal=False):
    """(K, 5) flat indices: each pixel, then its 4 neighbours (clamped at the image's border);
    ``diagonal``: (K, 9), the 4 diagonal neighbours too."""
    j, i = np.divmod(pixels, width)
    return np.stack([np.clip(j + dj, 0, height - 1) * width + np.clip(i + di, 0, width - 1)
                     for di, dj in OFFSETS[:9 if diagonal else 5]], axis=1)


def _beyond_border(geometry, scene, pixels, hits):
    """``hits`` ((K, 9): what the rays of _around's pixels hit) with what float32 rays through
    the centres of the neighbours outside the image hit, in place of the clamped ones': an
    edge along the border may have its other side seen by no pixel's ray."""
    width, height = geometry.camera.width, geometry.camera.height
    j, i = np.divmod(pixels, width)
    col = i[:, None] + np.array([di for di, _ in OFFSETS])
    row = j[:, None] + np.array([dj for _, dj in OFFSETS])
    outside = (col < 0) | (col >= width) | (row < 0) | (row >= height)
    if not outside.any():
        return hits
    o, d = native_rays_at(geometry.camera, col[outside], row[outside])
    hits = hits.copy()
    hits[outside] = first_hits(geometry, scene, o - geometry.shift, d)
    return hits


def _border(width, height):
    """Flat indices of the image's outermost pixels."""
    rows = np.arange(height) * width
    return index_sets.unique(np.concatenate([np.arange(width), rows, rows + width - 1,
                                     (height - 1) * width + np.arange(width)]))


def _decide_pixels(geometry, scene, pixels, hits_at, width, height):
    """Native's answer (file index or -1, t) for the primary rays of ``pixels``."""
    around = _around(pixels, width, height, diagonal=True)
    hits = hits_at(around.ravel()).reshape(around.shape)  # what their rays hit
    hits = _beyond_border(geometry, scene, pixels, hits)
    chosen, best_t, _ = _decide_rays(geometry, scene, native_rays(geometry.camera, pixels), hits)
    return chosen, best_t


def _on_an_edge(geometry, prims, points):
    """Whether each of ``points`` (native's points on the primitives ``prims``) is a triangle's
    point within ON_EDGE of its coordinates from the line of one of the triangle's edges."""
    kind, a, b, c = geometry.prims(prims)
    reach = ON_EDGE * np.maximum(np.abs(points).max(axis=1), np.abs(a).max(axis=1))
    near = np.zeros(len(prims), dtype=bool)
    for p, q in ((a, b), (b, c), (c, a)):
        e = q - p
        away = _cross(e, points - p)  # (|e x (x - p)| / |e|: the distance from the line)
        near |= _dot(away, away) <= (reach * reach) * _dot(e, e)
    return near & (kind == 0)


def _touching(geometry, slots, points, reach=None):
    """Every (slot, primitive) pair whose box (Tables.boxes) holds the point (within 1e-9 of
    its coordinates; ``reach``: (N, 3), or within that much): what a ray leaving ``points`` at
    an epsilon that is rounding may meet at t ~ 1e-15, whether or not it shares a vertex with
    the surface left; with ``reach``, what lies in a box around a piece of ray."""
    if not len(points):  # (the boxes: built only when asked)
        return slots[:0], slots[:0]
    tables = geometry.tables
    found = list(tables.box_grid.pairs(points) if reach is None else
                 tables.box_sweep.pairs(points, reach))
    rows, prims = (np.concatenate(x) for x in zip(*found)) if found else (slots[:0],) * 2
    return slots[rows], prims


def _passed_in_front(geometry, rays, pairs, own, best_t):
    """The (slot, triangle) pairs of ``pairs`` whose triangle is of another object than the
    ray's own hit and whose plane the ray crosses before its answer (at ``best_t``; inf:
    none), by more than rounding, beside the triangle (formulas.beside): the ray passed just
    outside it."""
    slots, prims = pairs
    kind, a, b, c = geometry.prims(prims)
    o, d = rays[0][slots], rays[1][slots]
    n = _cross(b - a, c - a)
    with np.errstate(divide="ignore", invalid="ignore"):
        plane = _dot(n, a - o) / _dot(n, d)
    foreign = geometry.object_of(prims) != geometry.object_of(own[slots])
    before = (kind == 0) & foreign & (plane > 0) & (plane < best_t[slots] * (1 - 1e-9))
    before[before] = beside(_dot, np.maximum, o[before] + d[before] * plane[before, None],
                            a[before], b[before], c[before])
    return slots[before], prims[before]


def _decide_rays(geometry, scene, rays, hits, leaving=None, skipped=None):
    """Native's answer (file index or -1, t, whether Embree's own pick was kept) for ``rays``
    (origins, directions in the file's coordinates), whose candidates are ``hits`` ((K, 5) or
    (K, 9) file indices or -1: what the ray itself, then what its neighbours' rays hit) and,
    where given, ``leaving`` (K,): the surface each ray leaves, the triangles sharing a
    vertex with it and the primitives whose box holds the ray's origin, for an epsilon that is
    rounding (a ray leaving its triangle within rounding of an edge, as native's points on an
    edge do, may hit the one across it at t ~ 1e-15); where given, ``skipped`` (K,): how much
    of the ray a float32 re-cast of it skipped, starting further off its surface than
    epsilon (the primitives in a box around that piece are candidates too)."""
    own = hits[:, 0]
    slots = np.repeat(np.arange(len(own)), hits.shape[1])
    prims = hits.ravel()
    if leaving is not None:
        edge = np.flatnonzero(_on_an_edge(geometry, leaving, rays[0]))
        fan_slots, fan = geometry.sharing(edge, leaving[edge])
        # and whatever touches the ray's origin (a box's face standing on the floor left)
        touch_slots, touch = _touching(geometry, np.arange(len(own)), rays[0])
        slots = np.concatenate([slots, np.arange(len(own)), fan_slots, touch_slots])
        prims = np.concatenate([prims, leaving, fan, touch])
    if skipped is not None:
        # (a flat piece within a huge surface's float32 rounding above it: the re-cast
        # starts beyond it)
        along = np.flatnonzero(skipped > 0)
        half = rays[1][along] * (skipped[along, None] / 2)
        near_slots, near = _touching(geometry, along, rays[0][along] + half, np.abs(half))
        slots, prims = np.concatenate([slots, near_slots]), np.concatenate([prims, near])
    pairs = _pairs(slots, prims)
    chosen, best_t, (front_slot, front_plane) = _decide(geometry, rays, *pairs)
    # a triangle of another object passed in front of the answer: across its edges may lie a
    # sliver that no candidate names (as edge_passes.NearestRays tests)
    passed_slots, passed = _passed_in_front(geometry, rays, pairs, own, best_t)
    if len(passed):  # (the nearest of the answer and those: the nearest of all)
        redone = index_sets.unique(passed_slots)
        more = _pairs(np.concatenate([redone, np.repeat(passed_slots, 3)]),
                      np.concatenate([chosen[redone], geometry.across(passed).ravel()]))
        c6, t6, (f6, p6) = _decide(geometry, rays, *more)
        chosen[redone], best_t[redone] = c6[redone], t6[redone]
        pairs = tuple(np.concatenate(x) for x in zip(pairs, more))
        front_slot = np.concatenate([front_slot, f6])
        front_plane = np.concatenate([front_plane, p6])
    # Where the ray passes within rounding of an edge of the answer or of a triangle in front
    # of it, the primitive on the other side of that edge may be one no neighbour hit (many
    # triangles at a vertex, an edge along the image's border): try again with the triangles
    # sharing a vertex with any of its candidates. So too where native's answer is not the one
    # float32 hit: float32's ray (its own rounding, far wider than native's) may have crossed
    # an edge that native's ray did not.
    widened = chosen != own
    widened[front_slot] = True
    again = np.flatnonzero(widened)
    if len(again):
        mine = widened[pairs[0]]
        triangle = mine & (geometry.prims(pairs[1])[0] == 0)
        slots, prims = geometry.sharing(pairs[0][triangle], pairs[1][triangle])
        slot_list, prim_list = [pairs[0][mine], slots], [pairs[1][mine], prims]
        c2, t2, _ = _decide(geometry, rays, *_pairs(np.concatenate(slot_list), np.concatenate(prim_list)))
        chosen[again], best_t[again] = c2[again], t2[again]
        slot_list, prim_list = slot_list + [again], prim_list + [chosen[again]]
        # nothing, or an answer beyond the plane of a triangle whose edge the ray passed: what
        # lies just behind that plane (no neighbour's ray need have met it)
        plane = np.full(len(own), -np.inf)
        np.maximum.at(plane, front_slot, front_plane)
        beyond = plane[again] * (1 + 1e-3)
        lost = again[(beyond > 0) & ((chosen[again] < 0) | (best_t[again] > beyond))]
        if len(lost):
            o, d = rays[0][lost], rays[1][lost]
            start = o + d * (plane[lost] * (1 + 1e-3))[:, None] - geometry.shift
            behind = first_hits(geometry, scene, start, d)
            slots = np.concatenate(slot_list + [lost])
            mine = index_sets.member(slots, lost)  # (those rays' candidates alone)
            c3, t3, _ = _decide(geometry, rays, *_pairs(
                slots[mine], np.concatenate(prim_list + [behind])[mine]))
            chosen[lost], best_t[lost] = c3[lost], t3[lost]
    # through an edge of the answer another object's primitive may pass, a neighbour of no
    # candidate (a knife's edge lying on a box's top): what touches the hit point there
    edged = index_sets.unique(front_slot)
    edged = edged[chosen[edged] >= 0]
    points = rays[0][edged] + rays[1][edged] * best_t[edged, None]
    touch_slots, touch = _touching(geometry, edged, points)
    other = geometry.object_of(touch) != geometry.object_of(chosen[touch_slots])
    touch_slots, touch = touch_slots[other], touch[other]  # (its own object's: widened above)
    if len(touch):
        c5, t5, _ = _decide(geometry, rays, *_pairs(np.concatenate([edged, touch_slots]),
                                                     np.concatenate([chosen[edged], touch])))
        chosen[edged], best_t[edged] = c5[edged], t5[edged]
    # another object's triangle in the answer's plane may be native's, hit by no ray
    answered = np.flatnonzero(chosen >= 0)
    points = rays[0][answered] + rays[1][answered] * best_t[answered, None]
    slots, prims = coplanar.of(geometry).overlapping(answered, chosen[answered], points)
    if len(slots):
        c4, t4, _ = _decide(geometry, rays, *_pairs(np.concatenate([answered, slots]),
                                                     np.concatenate([chosen[answered], prims])))
        chosen[answered], best_t[answered] = c4[answered], t4[answered]
    # native may miss only where a neighbour missed too (else keep Embree's pick)
    kept = (chosen < 0) & ~(hits < 0).any(axis=1)
    return np.where(kept, own, chosen), best_t, kept


