"""Which rays watertight.refine must decide again: those that pass near enough to an edge for
float32 and the native tracer to disagree.

refine decides a ray on the host, exactly as native does, among the primitives the ray and
its image neighbours hit. That costs far more per ray than the render kernel, and of the
boundary rays (a pixel at a shape boundary or a seam, at a shadow's edge or a reflection's)
almost all pass far from any edge, where both engines agree. So ``select`` finds the boundary
rays from what the kernel recorded (``Hits``) and tests each, in Dr.Jit (Float64, all
threads), against the same candidates with native's own edge test and a margin: a ray whose
own hit is surely inside (and surely nearer, or surely within a shadow ray's reach) and whose
other candidates are surely missed or surely farther keeps the answer float32 gave; only the
rest go to refine. "Surely": every edge function beyond CLEAR_EDGE of native's rounding bounds
(refine itself looks near edges only within 1e6 of them), every t beyond CLEAR_T of the sizes
it is computed from.

``Tables`` (built once per scene): the primitives in file order (corner indices, a sphere's
radius, the vertices in double), and per id the kernel records (``Tables.hit_id``) its file
index and its shape.
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from .integrator import MIN_OFFSET_COSINE, OFFSET_ULPS, PRIMITIVE_ULPS

NONE = 0xFFFFFFFF  # no primitive (a file index) or no say; a recorded id: no ray cast
MISS = 0xFFFFFFFE  # a recorded id: the ray hit nothing
# Just outside refine's own band (1e6 roundings: it looks for triangles across an edge there):
# this kernel's edge functions and refine's differ by well under one rounding bound.
CLEAR_EDGE = 1.1e6
CLEAR_T = 1e-9
# near_own_edge: how near an edge of the triangle it hit a primary ray must pass to be looked at
# although no neighbour hits another shape (Embree's float32 ray and vertices are each off by
# about one rounding of their size).
EDGE_ROUNDINGS = 64


class Tables:
    """A scene's primitives for the in-kernel tests (Dr.Jit arrays), from watertight.Geometry."""

    def __init__(self, geometry, scene):
        count = int(geometry.starts[-1])
        kind, corners, obj = geometry.corners(np.arange(count, dtype=np.int64))
        self.corner = mi.UInt32(corners.astype(np.uint32).ravel())
        self.radius = mi.Float64(np.where(kind == 1, geometry.radius[obj], 0.0))
        self.vertices = mi.Float64(geometry.vertices.ravel())
        self.shift = _point(geometry.shift)
        # Every primitive of the scene's shapes gets an id (its shape's offset + its index):
        # what the render kernel records per ray (Tables.hit_id); per id its file index and
        # its shape (1, 2, ...: one per Mitsuba shape).
        offsets, file_of, shape_of, at = {}, [], [], 0
        for number, shape in enumerate(scene.shapes(), start=1):
            if shape.id() not in geometry.by_shape:
                continue
            n = shape.primitive_count()
            offsets[dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0]] = at
            file_of.append(geometry.file_index(shape.id(), np.arange(n, dtype=np.int64)))
            shape_of.append(np.full(n, number))
            at += n
        if at >= MISS:
            raise ValueError("ceng2mi_whitted: too many primitives for the edge decisions")
        table = np.full(max(offsets, default=0) + 1, NONE, dtype=np.uint32)
        for reg, offset in offsets.items():
            table[reg] = offset
        self.shape_offset = mi.UInt32(table)
        # (a last entry for MISS and NONE, clamped there: no file index, shape 0)
        self.file_np = np.concatenate(file_of + [[-1]]).astype(np.int32)
        self.file_of = mi.UInt32(self.file_np.view(np.uint32))
        self.shape_np = np.concatenate(shape_of + [[0]]).astype(np.uint32)
        self.shape_of = mi.UInt32(self.shape_np)
        self.count = at
        self.light_table = mi.Float64(np.asarray(geometry.lights, dtype=np.float64).ravel())
        self.epsilon = dr.opaque(mi.Float64, geometry.epsilon)
        self._camera(geometry)

    def _camera(self, geometry):
        """The native camera (watertight.camera_frame, numpy, once) as kernel constants."""
        e, u, v, q, span = geometry.camera_frame()
        self.span = [dr.opaque(mi.Float64, float(x)) for x in span]
        self.width = dr.opaque(mi.UInt32, geometry.camera.width)
        self.height = dr.opaque(mi.UInt32, geometry.camera.height)
        self.e, self.u, self.v, self.q = (_point(x) for x in (e, u, v, q))

    def hit_id(self, shape, prim, valid):
        """The id the render kernel records of a hit (shape pointer, primitive index, valid):
        MISS for a miss (or a shape that is not the scene's)."""
        reg = dr.reinterpret_array(mi.UInt32, shape)
        inside = valid & (reg < dr.width(self.shape_offset))
        offset = dr.gather(mi.UInt32, self.shape_offset, reg, inside)
        return dr.select(inside & (offset != NONE), offset + prim, MISS)

    def _entry(self, ids):
        return dr.minimum(ids, self.count)

    def file_index(self, ids):
        """The file index of recorded hits (NONE: a miss, or no bounce)."""
        return dr.gather(mi.UInt32, self.file_of, self._entry(ids))

    def shape(self, ids):
        """The shape (1, 2, ...; 0: a miss) of recorded hits."""
        return dr.gather(mi.UInt32, self.shape_of, self._entry(ids))

    def primary_rays(self, pixels):
        """native_rays in Dr.Jit: (origin, direction) of flat pixel indices."""
        row = pixels // self.width
        col = pixels - row * self.width
        su = (mi.Float64(col) + 0.5) * self.span[0] / mi.Float64(self.width)
        sv = (mi.Float64(row) + 0.5) * self.span[1] / mi.Float64(self.height)
        s = (self.q + self.u * su) - self.v * sv
        d = s - self.e
        return mi.Point3d(self.e), d / dr.sqrt(dr.dot(d, d))

    def primitive(self, f, active):
        """(a, b, c, radius) of file indices ``f``: a triangle's vertices (radius 0), a sphere's
        centre in a."""
        corner = [dr.gather(mi.UInt32, self.corner, 3 * f + k, active) for k in range(3)]
        a, b, c = (dr.gather(mi.Point3d, self.vertices, i, active) for i in corner)
        return a, b, c, dr.gather(mi.Float64, self.radius, f, active)

    def surface(self, o, d, f, active):
        """(t, p, n, scale) of native's hit of primitive ``f`` along o + t*d: Moller-Trumbore's
        t or the smaller positive root, p = o + t*d, the normal, and the primitive's size that
        float32 rounds it at (integrator._surface)."""
        a, b, c, radius = self.primitive(f, active)
        sphere = radius > 0
        e1, e2 = b - a, c - a
        t_tri = dr.dot(e2, dr.cross(o - a, e1)) / dr.dot(e1, dr.cross(d, e2))
        t_sph = _sphere(o, d, a, radius)[0]
        t = dr.select(sphere, t_sph, t_tri)
        p = o + d * t
        n_tri = dr.cross(e1, e2)
        n = dr.select(sphere, (p - a) / radius, n_tri / dr.sqrt(dr.dot(n_tri, n_tri)))
        size = lambda x: _largest(x - self.shift)
        scale = dr.select(sphere, size(a) + radius,
                          dr.maximum(size(a), dr.maximum(size(b), size(c))))
        return t, p, n, scale

    def near_own_edge(self, o, d, own):
        """Per ray o + t*d: whether it passes within EDGE_ROUNDINGS float32 roundings of an
        edge of the triangle float32 hit (``own``, a file index): there Embree may have taken
        the triangle across the edge, which inside one shape (a mesh's flat-shaded faces) is no
        shape boundary."""
        hit = own != NONE
        a, b, c, radius = self.primitive(own, hit)
        size = dr.maximum(dr.maximum(_largest(o - self.shift), _largest(a - self.shift)),
                          dr.maximum(_largest(b - self.shift), _largest(c - self.shift)))
        reach = EDGE_ROUNDINGS * 2.0 ** -24 * size
        near = mi.Bool(False)
        for p, q in ((a, b), (b, c), (c, a)):
            # |d.((p - o) x (q - o))| / |(q - p) x d|: the ray's distance from the edge's line
            e = dr.dot(d, dr.cross(p - o, q - o))
            near |= dr.abs(e) <= reach * dr.norm(dr.cross(q - p, d))
        return hit & (radius == 0) & near

    def test(self, o, d, f, active):
        """Native's test of primitive ``f`` against o + t*d, with margins: (t, surely hit at
        that t, surely missed, t's uncertainty)."""
        a, b, c, radius = self.primitive(f, active)
        sphere = radius > 0
        t_tri, hit_tri, miss_tri, err_tri = _triangle(o, d, a, b, c)
        t_sph, hit_sph, miss_sph, err_sph = _sphere_margins(o, d, a, radius)
        return (dr.select(sphere, t_sph, t_tri), active & dr.select(sphere, hit_sph, hit_tri),
                ~active | dr.select(sphere, miss_sph, miss_tri),
                dr.select(sphere, err_sph, err_tri))

    def nearest_unsure(self, o, d, own, other):
        """Per (ray, candidate) pair: whether native's nearest hit of the ray might not be
        ``own`` (its float32 hit, a file index; NONE: none) for what this pair knows: ``own``
        not surely hit, or ``other`` (NONE: no say) not surely missed nor surely farther."""
        has_own = own != NONE
        t0, hit0, _, err0 = self.test(o, d, own, has_own)
        says = (other != NONE) & (other != own)
        t, hit, miss, err = self.test(o, d, other, says)
        fine = ~says | miss | (has_own & hit & (t > t0 + err0 + err))
        return (has_own & ~hit0) | ~fine

    def blocked_unsure(self, o, d, reach, blocked, other, own):
        """Per (shadow ray, candidate) pair: whether native's answer (blocked by a hit at
        0 < t < reach) might not be ``blocked``, float32's, for what this pair knows: the
        ray's own first hit (``own``: this pair is the ray with itself) not surely within
        reach, or, for a free ray, ``other`` (NONE: no say) not surely out of reach."""
        says = other != NONE
        t, hit, miss, err = self.test(o, d, other, says)
        free = ~says | miss | (hit & (t > reach + err))
        held = hit & (t < reach - err)
        return dr.select(blocked, own & ~held, ~free)


def _point(x):
    """A 3-vector of doubles as a kernel constant (opaque: not in the kernel's source)."""
    return dr.opaque(mi.Point3d, tuple(float(c) for c in x))


def _largest(v):
    return dr.maximum(dr.maximum(dr.abs(v.x), dr.abs(v.y)), dr.abs(v.z))


def _pick(v, k):
    """Component k (per ray) of a 3-vector."""
    return dr.select(k == 0, v.x, dr.select(k == 1, v.y, v.z))


def _triangle(o, d, a, b, c):
    """watertight.triangle_t's shear test with margins: (Moller-Trumbore t, surely hit, surely
    missed, t's uncertainty)."""
    ad = dr.abs(d)
    zero, one, two = mi.UInt32(0), mi.UInt32(1), mi.UInt32(2)
    kz = dr.select(ad.x >= ad.y, dr.select(ad.x >= ad.z, zero, two),
                   dr.select(ad.y >= ad.z, one, two))
    kx = dr.select(kz == 2, zero, kz + 1)
    ky = dr.select(kx == 2, zero, kx + 1)
    swap = _pick(d, kz) < 0
    kx, ky = dr.select(swap, ky, kx), dr.select(swap, kx, ky)
    dz = _pick(d, kz)
    sx, sy = _pick(d, kx) / dz, _pick(d, ky) / dz

    def project(v):
        az = _pick(v, kz) - _pick(o, kz)
        ax, ay = _pick(v, kx) - _pick(o, kx), _pick(v, ky) - _pick(o, ky)
        mx, my = sx * az, sy * az
        return ax - mx, ay - my, dr.abs(ax) + dr.abs(mx), dr.abs(ay) + dr.abs(my)

    proj = [project(v) for v in (a, b, c)]
    positive, negative = mi.Bool(True), mi.Bool(True)
    some_pos, some_neg = mi.Bool(False), mi.Bool(False)
    for i, j in ((0, 1), (1, 2), (2, 0)):
        p, q = proj[i], proj[j]
        e = q[0] * p[1] - q[1] * p[0]
        clear = CLEAR_EDGE * 2e-15 * (q[2] * p[3] + q[3] * p[2])
        pos, neg = e > clear, e < -clear
        positive &= pos
        negative &= neg
        some_pos |= pos
        some_neg |= neg
    e1, e2 = b - a, c - a
    normal = dr.cross(e1, e2)
    det = dr.dot(e1, dr.cross(d, e2))
    t = dr.dot(e2, dr.cross(o - a, e1)) / det
    # t's rounding grows as the ray grazes the plane (1 / cos); a ray along it is unclear
    cosine = dr.abs(det) / dr.sqrt(dr.dot(normal, normal))
    size = dr.maximum(_largest(o), dr.maximum(_largest(a), dr.maximum(_largest(b), _largest(c))))
    err = CLEAR_T * size / dr.maximum(cosine, 1e-300)
    graze = cosine < 1e-6
    inside = positive | negative
    hit = inside & ~graze & (t > err)
    miss = (some_pos & some_neg) | (inside & ~graze & (t < -err))
    return t, hit, miss, err


def _sphere(o, d, centre, radius):
    """watertight.sphere_t in Dr.Jit: (t, the two roots, the discriminant, its scale, t's
    uncertainty)."""
    oc = o - centre
    qa, qb = dr.dot(d, d), dr.dot(d, oc)
    qc = dr.dot(oc, oc) - radius * radius
    disc = qb * qb - qa * qc
    sq = dr.sqrt(dr.maximum(disc, 0.0))
    t1, t2 = (-qb - sq) / qa, (-qb + sq) / qa
    scale = qb * qb + qa * (dr.dot(oc, oc) + radius * radius)
    err = CLEAR_T * (dr.abs(qb) + sq + radius + _largest(oc)) / qa
    return dr.select(t1 > 0, t1, t2), t1, t2, disc, scale, err


def _sphere_margins(o, d, centre, radius):
    """The sphere test with margins: (t, surely hit, surely missed, t's uncertainty)."""
    t, t1, t2, disc, scale, err = _sphere(o, d, centre, radius)
    clear_disc = CLEAR_T * scale
    # the smaller root clearly positive, or clearly negative with the larger clearly positive
    hit = (disc > clear_disc) & ((t1 > err) | ((t1 < -err) & (t2 > err)))
    miss = (disc < -clear_disc) | ((disc > clear_disc) & (t2 < -err))
    return t, hit, miss, err


class Hits:
    """What the render kernel recorded per pixel for refine (Dr.Jit arrays, evaluated with the
    image; integrator.HomeworkIntegrator.trace): ``prims`` and ``reflected`` (Tables.hit_id of
    the primary hit and of the first mirror bounce's, NONE: no bounce cast; None: no mirror in
    the scene) and ``words`` (per 16 lights, one UInt32: bit k, light k's shadow ray blocked;
    bit 16 + k, its term adds half a level or more)."""

    def __init__(self, prims, reflected, words, lights):
        self.prims, self.reflected, self.words, self.lights = prims, reflected, words, lights

    def arrays(self):
        return [self.prims] + self.words + ([self.reflected] if self.reflected is not None else [])


def _bit(word, k):
    """Bit k of UInt32 words (Dr.Jit or numpy alike)."""
    return ((word >> k) & 1) != 0


BLOCKED_BITS = 0xFFFF


# (column, row) steps to a pixel's candidates: itself, then its 4 (8) neighbours
AROUND4 = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))
AROUND8 = AROUND4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


def _step(pixels, di, dj, width, height):
    """The pixel (di, dj) away, clamped at the image's border."""
    row = pixels // width
    col = pixels - row * width
    c = dr.clip(mi.Int32(col) + di, 0, mi.Int32(width) - 1)
    r = dr.clip(mi.Int32(row) + dj, 0, mi.Int32(height) - 1)
    return mi.UInt32(r) * width + mi.UInt32(c)


def _differs(values, pixels, width, height, around=AROUND4):
    """Per pixel of ``pixels``: whether ``values`` (per image pixel, Dr.Jit) differ from a
    neighbour's (``around``); a list of arrays: in any of them."""
    values = values if isinstance(values, list) else [values]
    found = mi.Bool(False)
    for di, dj in around[1:]:
        near = _step(pixels, di, dj, width, height)
        for v in values:
            found |= dr.gather(type(v), v, near) != dr.gather(type(v), v, pixels)
    return found


def _pairs(pixels, around, width, height):
    """Every (pixel, candidate pixel) pair of ``pixels`` and the pixels ``around`` them:
    (index of the pixel in ``pixels``, index in ``around``, the pixel, the candidate pixel)."""
    pair = dr.arange(mi.UInt32, dr.width(pixels) * len(around))
    slot = pair // len(around)
    which = pair - slot * len(around)
    pixel = dr.gather(mi.UInt32, pixels, slot)
    di = dr.gather(mi.Int32, mi.Int32([a[0] for a in around]), which)
    dj = dr.gather(mi.Int32, mi.Int32([a[1] for a in around]), which)
    return slot, which, pixel, _step(pixel, di, dj, width, height)


def _unsure_pixels(pixels, slot, unsure):
    """The ``pixels`` with an unsure pair (numpy flat indices)."""
    mark = dr.zeros(mi.Bool, dr.width(pixels))
    dr.scatter(mark, True, slot, unsure)
    unsure = dr.compress(mark)
    if not dr.width(unsure):
        return NO_PIXELS
    return np.asarray(dr.gather(mi.UInt32, pixels, unsure), dtype=np.int64)


NO_PIXELS = np.zeros(0, dtype=np.int64)


def select(tables, scene, hits, width, height):
    """The rays refine must decide (numpy flat pixel indices): ``primary``, ``shadows`` (one
    array per light) and ``reflections``, the boundary pixels of each kind (as
    watertight._boundaries finds them) that near_edges cannot call surely decided. They are
    looked for among the pixels whose primary hit, shadows or first reflected hit differ from
    a neighbour's (or with a mirror bounce on the image's border)."""
    every = dr.arange(mi.UInt32, width * height)
    # the image's size as kernel inputs, not literals: one compiled kernel for every resolution
    width, height = dr.opaque(mi.UInt32, width), dr.opaque(mi.UInt32, height)
    boundary = _differs(hits.prims, every, width, height)
    for w in hits.words:
        boundary |= _differs(w & BLOCKED_BITS, every, width, height, AROUND8)
    if hits.reflected is not None:
        boundary |= (hits.reflected != NONE) & (
            _on_border(every, width, height) | _differs(hits.reflected, every, width, height))
    near = dr.compress(boundary)
    out = {"primary": NO_PIXELS, "shadows": [NO_PIXELS] * hits.lights, "reflections": NO_PIXELS}
    if not dr.width(near):
        return out
    prims = dr.gather(mi.UInt32, hits.prims, near)
    files = tables.file_index(prims)
    lit = files != NONE

    def among(mask):
        return dr.gather(mi.UInt32, near, dr.compress(mask))

    def narrowed(mask, test):
        """``mask`` (per pixel of ``near``) and ``test``, computed only where ``mask`` is set:
        test(pixels, their indices in near)."""
        at = dr.compress(mask)
        out = dr.zeros(mi.Bool, dr.width(near))
        if dr.width(at):
            dr.scatter(out, test(dr.gather(mi.UInt32, near, at), at), at)
        return out

    # another shape than a 4-neighbour's; or another triangle, near an edge of its own
    other_shape, other_prim = _others(tables, hits.prims, near, prims, width, height)
    seam = narrowed(other_prim & ~other_shape, lambda px, at: tables.near_own_edge(
        *tables.primary_rays(px), dr.gather(mi.UInt32, files, at)))
    out["primary"] = primary(tables, hits, among(other_shape | seam), width, height)
    # per light: another shadow than an 8-neighbour's, where the light matters (16 lights a
    # word: bit i of ``edges`` for light 16 j + i)
    for j, w in enumerate(hits.words):
        own = dr.gather(mi.UInt32, w, near)
        changed = mi.UInt32(0)
        for di, dj in AROUND8[1:]:
            changed |= dr.gather(mi.UInt32, w, _step(near, di, dj, width, height)) ^ own
        edges = changed & (own >> 16) & dr.select(lit, mi.UInt32(BLOCKED_BITS), 0)
        lights = list(range(16 * j, min(16 * j + 16, hits.lights)))
        for k, found in zip(lights, shadows(tables, scene, hits, j, lights, near, edges,
                                            width, height)):
            out["shadows"][k] = found
    if hits.reflected is None:
        return out
    # mirror pixels: the same for the first reflected hit, and the image's border
    reflected = dr.gather(mi.UInt32, hits.reflected, near)
    mirror = lit & (reflected != NONE)
    other_shape, other_prim = _others(tables, hits.reflected, near, reflected, width, height)
    seam = narrowed(mirror & other_prim & ~other_shape, lambda px, at: tables.near_own_edge(
        *native_reflections(tables, px, dr.gather(mi.UInt32, files, at)),
        tables.file_index(dr.gather(mi.UInt32, reflected, at))))
    edge = mirror & (_on_border(near, width, height) | other_shape)
    out["reflections"] = reflections(tables, hits, among(edge | seam), width, height)
    return out


def _others(tables, ids, pixels, own, width, height):
    """Per pixel of ``pixels`` (recorded hits ``own``): whether a 4-neighbour's hit (``ids``,
    per image pixel) is on another shape (or none where it has one, or the other way round),
    and whether it is another primitive."""
    shape = tables.shape(own)
    other_shape, other_prim = mi.Bool(False), mi.Bool(False)
    for di, dj in AROUND4[1:]:
        nb = dr.gather(mi.UInt32, ids, _step(pixels, di, dj, width, height))
        other_shape |= (tables.shape(nb) != shape) | ((nb == NONE) != (own == NONE))
        other_prim |= nb != own
    return other_shape, other_prim


def _on_border(pixels, width, height):
    row = pixels // width
    col = pixels - row * width
    return (row == 0) | (row == height - 1) | (col == 0) | (col == width - 1)


def native_points(tables, pixels, own):
    """Native's primary ray direction, hit point, normal and size (Tables.surface) at
    ``pixels``, whose primary hit is file index ``own``."""
    o, d = tables.primary_rays(pixels)
    _, p, n, scale = tables.surface(o, d, own, own != NONE)
    return d, p, n, scale


def native_reflections(tables, pixels, own):
    """Native's first reflected ray (origin, direction) at ``pixels`` (primary hit ``own``):
    r = d - 2 (d.n) n, origin p + r*eps."""
    d, p, n, _ = native_points(tables, pixels, own)
    r = d - n * (2 * dr.dot(d, n))
    return p + r * tables.epsilon, r


def _files(tables, ids, pixels):
    """File indices of the recorded hits ``ids`` (per image pixel) at ``pixels``."""
    return tables.file_index(dr.gather(mi.UInt32, ids, pixels))


def primary(tables, hits, pixels, width, height):
    """The ``pixels`` (at a shape boundary or a seam) whose primary ray is not surely decided
    as float32 decided it (numpy flat indices)."""
    if not dr.width(pixels):
        return NO_PIXELS
    slot, which, pixel, near = _pairs(pixels, AROUND4, width, height)
    o, d = tables.primary_rays(pixel)
    unsure = tables.nearest_unsure(o, d, _files(tables, hits.prims, pixel),
                                   _files(tables, hits.prims, near))
    return _unsure_pixels(pixels, slot, unsure)


def shadows(tables, scene, hits, word, lights, near, edges, width, height):
    """Per light of ``lights`` (those of shadow word ``word``): the pixels of ``near`` at the
    edge of its shadow (bit i of ``edges`` for the i-th light) whose shadow ray is not surely
    decided as float32 decided it (numpy flat indices). The candidates are what the shadow
    rays of the pixel and its 8 neighbours hit first, cast again from native's origins where
    float32 found them blocked (as watertight._decide_shadows casts them). All the lights go
    through one pass: entry = (pixel, light)."""
    count = dr.width(near)
    entry = dr.arange(mi.UInt32, count * len(lights))
    bit = entry // count
    at = entry - bit * count
    entries = dr.compress(_bit(dr.gather(mi.UInt32, edges, at), bit))
    if not dr.width(entries):
        return [NO_PIXELS] * len(lights)
    entry_bit = dr.gather(mi.UInt32, bit, entries)
    pixels = dr.gather(mi.UInt32, near, dr.gather(mi.UInt32, at, entries))
    slot, which, pixel, nb = _pairs(pixels, AROUND8, width, height)
    bit = dr.gather(mi.UInt32, entry_bit, slot)

    def blocked_at(px):
        return _bit(dr.gather(mi.UInt32, hits.words[word], px), bit)

    # the pairs that can tell: a blocked ray with itself, a free one with a blocked neighbour
    blocked = blocked_at(pixel)
    keep = dr.compress(dr.select(blocked, which == 0, blocked_at(nb)))
    if not dr.width(keep):
        return [NO_PIXELS] * len(lights)
    slot, which, pixel, nb, blocked, bit = (dr.gather(type(v), v, keep)
                                            for v in (slot, which, pixel, nb, blocked, bit))
    light = dr.gather(mi.Point3d, tables.light_table, bit + 16 * word)
    occluder = _occluders(tables, scene, light, nb, _files(tables, hits.prims, nb))
    _, p, _, _ = native_points(tables, pixel, _files(tables, hits.prims, pixel))
    to_light = light - p
    dist = dr.norm(to_light)
    l = to_light / dist
    unsure = tables.blocked_unsure(p + l * tables.epsilon, l, dist, blocked, occluder, which == 0)
    mark = dr.zeros(mi.Bool, dr.width(entries))
    dr.scatter(mark, True, slot, unsure)
    unsure = dr.compress(mark)
    if not dr.width(unsure):
        return [NO_PIXELS] * len(lights)
    found = np.asarray(dr.gather(mi.UInt32, pixels, unsure), dtype=np.int64)
    of = np.asarray(dr.gather(mi.UInt32, entry_bit, unsure))
    return [np.unique(found[of == i]) for i in range(len(lights))]


def _occluders(tables, scene, light, pixels, own):
    """File index of what native's shadow ray toward ``light`` from each pixel's hit (``own``)
    meets first, found by float32 from a few roundings off the surface
    (watertight._decide_shadows' re-cast)."""
    _, p, n, scale = native_points(tables, pixels, own)
    to_light = light - p
    dist = dr.norm(to_light)
    l = to_light / dist
    size = dr.maximum(OFFSET_ULPS * _largest(p - tables.shift), PRIMITIVE_ULPS * scale)
    cosine = dr.maximum(dr.abs(dr.dot(n, l)), MIN_OFFSET_COSINE)
    offset = dr.maximum(tables.epsilon, 2.0 ** -24 * size / cosine)
    start = p + l * offset - tables.shift
    reach = dist - (offset - tables.epsilon)
    si = scene.ray_intersect(mi.Ray3f(mi.Point3f(start), mi.Vector3f(l), mi.Float(reach), 0.0,
                                      mi.Color0f()),
                             ray_flags=mi.RayFlags.Minimal, coherent=False)
    return tables.file_index(tables.hit_id(si.shape, si.prim_index, si.is_valid()))


def reflections(tables, hits, pixels, width, height):
    """The mirror ``pixels`` (whose reflected hit is another shape than a 4-neighbour's, a seam,
    or on the image's border) whose first reflected ray (native's) is not surely decided as
    float32 decided it."""
    if not dr.width(pixels):
        return NO_PIXELS
    slot, which, pixel, near = _pairs(pixels, AROUND4, width, height)
    o, r = native_reflections(tables, pixel, _files(tables, hits.prims, pixel))
    # a neighbour without a mirror hit has no say
    says = (dr.gather(mi.UInt32, hits.reflected, near) != NONE) \
        & (_files(tables, hits.prims, near) != NONE)
    other = dr.select(says, _files(tables, hits.reflected, near), NONE)
    unsure = tables.nearest_unsure(o, r, _files(tables, hits.reflected, pixel), other)
    return _unsure_pixels(pixels, slot, unsure)
