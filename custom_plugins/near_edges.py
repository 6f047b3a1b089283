"""Which rays watertight.refine must decide again: those that pass near enough to an edge for
float32 and the native tracer to disagree.

refine decides a ray on the host, exactly as native does, among the primitives the ray and
its image neighbours hit. That costs far more per ray than the render kernel, and of the rays
it was given (every pixel at a shape boundary, a shadow's edge or a reflection's) almost all
pass far from any edge, where both engines agree. So, in Dr.Jit (Float64, all threads), each
of those rays is first tested against the same candidates with native's own edge test and a
margin: a ray whose own hit is clearly inside (at a clearly nearer depth, or clearly within a
shadow ray's reach) and whose other candidates are clearly missed or clearly farther gets the
answer float32 gave, and only the rest go to refine. "Clearly": every edge function beyond
CLEAR_EDGE of native's rounding bounds (refine itself looks near edges only within 1e6 of
them), every t beyond CLEAR_T of the sizes it is computed from.

The tables (``Tables``) are built once per scene: the primitives in file order (corner
indices, a sphere's radius, the vertices in double) and the file index of each Mitsuba
primitive.
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from .integrator import MIN_OFFSET_COSINE, OFFSET_ULPS, PRIMITIVE_ULPS

NONE = 0xFFFFFFFF  # no primitive: a miss, or no say
INACTIVE = 0xFFFFF  # Hits' reflected shape of a pixel without a mirror bounce
SIG_LIGHTS = 24  # lights whose shadow bits ride in the signature (the rest: extra words)
CLEAR_EDGE = 4e6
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
        # file index of Mitsuba primitive (shape registry index, primitive index)
        offsets, file_of, at = {}, [], 0
        for shape in scene.shapes():
            if shape.id() not in geometry.by_shape:
                continue
            n = shape.primitive_count()
            offsets[dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0]] = at
            file_of.append(geometry.file_index(shape.id(), np.arange(n, dtype=np.int64)))
            at += n
        table = np.full(max(offsets, default=0) + 1, NONE, dtype=np.uint32)
        for reg, offset in offsets.items():
            table[reg] = offset
        self.shape_offset = mi.UInt32(table)
        # a small number per shape (0: a miss) for the packed signature (Hits)
        regs = [dr.reinterpret_array(mi.UInt32, mi.ShapePtr(x))[0] for x in scene.shapes()]
        dense = np.zeros(max(regs, default=0) + 1, dtype=np.uint32)
        dense[regs] = np.arange(1, len(regs) + 1)
        self.dense = mi.UInt32(dense)
        self.packable = len(regs) < INACTIVE
        self.file_of = mi.UInt32(np.concatenate(file_of + [[0]]).astype(np.uint32))
        self.lights = [_point(p) for p in geometry.lights]
        self.epsilon = dr.opaque(mi.Float64, geometry.epsilon)
        self._camera(geometry.camera)

    def _camera(self, camera):
        """native_rays' e, u, v, q and pixel steps (numpy, once) as kernel constants."""
        e = np.asarray(camera.position, dtype=np.float64)
        g = np.asarray(camera.gaze, dtype=np.float64)
        w = -g / np.sqrt(g @ g)
        u = np.cross(np.asarray(camera.up, dtype=np.float64), w)
        u = u / np.sqrt(u @ u)
        v = np.cross(w, u)
        left, right, bottom, top = (float(x) for x in camera.near_plane)
        q = (e - w * float(camera.near_distance)) + u * left + v * top
        self.width, self.height = camera.width, camera.height
        self.e, self.u, self.v, self.q = (_point(x) for x in (e, u, v, q))
        self.span = (right - left, top - bottom)

    def file_index(self, shapes, prims):
        """Per ray: the file index of its hit (shape registry index, primitive), NONE for a
        miss or a shape that is not the scene's."""
        offset = dr.gather(mi.UInt32, self.shape_offset, shapes, shapes < dr.width(self.shape_offset))
        known = (shapes != 0) & (shapes < dr.width(self.shape_offset)) & (offset != NONE)
        return dr.select(known, dr.gather(mi.UInt32, self.file_of, offset + prims, known), NONE)

    def primary_rays(self, pixels):
        """native_rays in Dr.Jit: (origin, direction) of flat pixel indices."""
        row = pixels // self.width
        col = pixels - row * self.width
        su = (mi.Float64(col) + 0.5) * self.span[0] / self.width
        sv = (mi.Float64(row) + 0.5) * self.span[1] / self.height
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
        t_sph, _, _ = _sphere(o, d, a, radius)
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
        size = dr.maximum(_largest(o - self.shift), dr.maximum(
            _largest(a - self.shift), dr.maximum(_largest(b - self.shift), _largest(c - self.shift))))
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
                ~active | dr.select(sphere, miss_sph, miss_tri), dr.select(sphere, err_sph, err_tri))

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
    """watertight.sphere_t in Dr.Jit: (t, discriminant, its scale)."""
    oc = o - centre
    qa, qb = dr.dot(d, d), dr.dot(d, oc)
    qc = dr.dot(oc, oc) - radius * radius
    disc = qb * qb - qa * qc
    sq = dr.sqrt(dr.maximum(disc, 0.0))
    t1 = (-qb - sq) / qa
    t = dr.select(t1 > 0, t1, (-qb + sq) / qa)
    scale = qb * qb + qa * (dr.dot(oc, oc) + radius * radius)
    return t, disc, scale


def _sphere_margins(o, d, centre, radius):
    """The sphere test with margins: (t, surely hit, surely missed, t's uncertainty)."""
    t, disc, scale = _sphere(o, d, centre, radius)
    oc = o - centre
    qa, qb = dr.dot(d, d), dr.dot(d, oc)
    sq = dr.sqrt(dr.maximum(disc, 0.0))
    t1, t2 = (-qb - sq) / qa, (-qb + sq) / qa
    err = CLEAR_T * (dr.abs(qb) + sq + radius + _largest(oc)) / qa
    clear_disc = CLEAR_T * scale
    # the smaller root clearly positive, or clearly negative with the larger clearly positive
    hit = (disc > clear_disc) & ((t1 > err) | ((t1 < -err) & (t2 > err)))
    miss = (disc < -clear_disc) | ((disc > clear_disc) & (t2 < -err))
    return t, hit, miss, err


class Hits:
    """What the render kernel found per pixel, packed for refine (Dr.Jit arrays, evaluated with
    the image): ``files`` (the primary hit's file index, NONE: a miss), ``reflected`` (the
    first mirror bounce's, NONE: none or a miss), ``sig`` (UInt64: the primary hit's shape
    (Tables.dense) in bits 0-19, the first bounce's in 20-39 (INACTIVE: no mirror bounce),
    the first SIG_LIGHTS lights' shadow bits from 40 on; a pixel at any boundary differs from
    a neighbour in it), ``more`` (UInt32 words of the other lights' shadow bits) and
    ``matters`` (UInt32 words: bit k of word k // 32, the light's term adds half a level or
    more)."""

    def __init__(self, tables, primary, shadows, bounce, count):
        reg = dr.reinterpret_array(mi.UInt32, primary[0])
        self.lights = len(shadows) // 2
        self.files = tables.file_index(reg, primary[1])
        sig = mi.UInt64(dr.gather(mi.UInt32, tables.dense, reg))
        if bounce:
            active, rshape, rprim = bounce
            rreg = dr.reinterpret_array(mi.UInt32, rshape)
            self.reflected = dr.select(active, tables.file_index(rreg, rprim), NONE)
            rdense = dr.select(active, dr.gather(mi.UInt32, tables.dense, rreg), INACTIVE)
        else:
            self.reflected = None
            rdense = mi.UInt32(INACTIVE)
        sig |= mi.UInt64(rdense) << 20
        words = (self.lights - SIG_LIGHTS + 31) // 32 if self.lights > SIG_LIGHTS else 0
        self.more = [dr.zeros(mi.UInt32, count) for _ in range(words)]
        self.matters = [dr.zeros(mi.UInt32, count) for _ in range((self.lights + 31) // 32)]
        for k in range(self.lights):
            blocked, counts = shadows[2 * k], shadows[2 * k + 1]
            if k < SIG_LIGHTS:
                sig |= dr.select(blocked, mi.UInt64(1 << (40 + k)), mi.UInt64(0))
            else:
                j = k - SIG_LIGHTS
                self.more[j // 32] |= dr.select(blocked, mi.UInt32(1 << (j % 32)), 0)
            self.matters[k // 32] |= dr.select(counts, mi.UInt32(1 << (k % 32)), 0)
        self.sig = sig

    def arrays(self):
        return [self.files, self.sig] + self.more + self.matters + (
            [self.reflected] if self.reflected is not None else [])


def shape_of(sig):
    return sig & INACTIVE


def reflected_shape_of(sig):
    return (sig >> 20) & INACTIVE


def blocked_bit(sig, more, k):
    """Whether light k's shadow ray was blocked (Dr.Jit or numpy arrays alike)."""
    if k < SIG_LIGHTS:
        return ((sig >> (40 + k)) & 1) != 0
    j = k - SIG_LIGHTS
    return ((more[j // 32] >> (j % 32)) & 1) != 0


# (column, row) steps to a pixel's candidates: itself, then its 4 (8) neighbours
AROUND4 = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))
AROUND8 = AROUND4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


def _step(pixels, di, dj, width, height):
    """The pixel (di, dj) away, clamped at the image's border."""
    row = pixels // width
    col = pixels - row * width
    c = dr.clip(mi.Int32(col) + di, 0, width - 1)
    r = dr.clip(mi.Int32(row) + dj, 0, height - 1)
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
    return np.asarray(dr.gather(mi.UInt32, pixels, dr.compress(mark)), dtype=np.int64)


NO_PIXELS = np.zeros(0, dtype=np.int64)


def select(tables, scene, hits, width, height):
    """The rays refine must decide (numpy flat pixel indices): ``primary``, ``shadows`` (one
    array per light) and ``reflections``, the boundary pixels of each kind (as
    watertight._boundaries finds them) that near_edges cannot call surely decided. The
    boundaries are looked for among the few pixels whose signature differs from an
    8-neighbour's (or with a mirror bounce on the image's border)."""
    every = dr.arange(mi.UInt32, width * height)
    boundary = _differs([hits.sig] + hits.more, every, width, height, AROUND8) \
        | _differs(hits.files, every, width, height)
    if hits.reflected is not None:
        mirror = reflected_shape_of(hits.sig) != INACTIVE
        boundary |= mirror & (_on_border(every, width, height)
                              | _differs(hits.reflected, every, width, height))
    near = dr.compress(boundary)
    out = {"primary": NO_PIXELS, "shadows": [NO_PIXELS] * hits.lights, "reflections": NO_PIXELS}
    if not dr.width(near):
        return out
    # what differs from the 4 and from the 8 neighbours, bit by bit
    words = [hits.sig] + hits.more
    own = [dr.gather(type(w), w, near) for w in words]
    x8 = [w ^ w for w in own]
    for k, (di, dj) in enumerate(AROUND8[1:]):
        nb = _step(near, di, dj, width, height)
        x8 = [x | (dr.gather(type(w), w, nb) ^ o) for x, w, o in zip(x8, words, own)]
        if k == 3:
            x4 = x8
    lit = dr.gather(mi.UInt32, hits.files, near) != NONE

    def among(mask):
        return dr.gather(mi.UInt32, near, dr.compress(mask))

    # a shape boundary, or near an edge of the triangle hit with a neighbour on another one
    files = dr.gather(mi.UInt32, hits.files, near)
    seam = _differs(hits.files, near, width, height) \
        & tables.near_own_edge(*tables.primary_rays(near), files)
    out["primary"] = primary(tables, hits.files, among((shape_of(x4[0]) != 0) | seam),
                             width, height)
    for k, light in enumerate(tables.lights):
        counts = ((dr.gather(mi.UInt32, hits.matters[k // 32], near) >> (k % 32)) & 1) != 0
        edge = lit & counts & blocked_bit(x8[0], x8[1:], k)
        out["shadows"][k] = shadows(tables, scene, hits, k, light, among(edge), width, height)
    if hits.reflected is None:
        return out
    mirrored = lit & (reflected_shape_of(own[0]) != INACTIVE)
    o, r = native_reflections(tables, near, hits.files)
    seam = _differs(hits.reflected, near, width, height) \
        & tables.near_own_edge(o, r, dr.gather(mi.UInt32, hits.reflected, near))
    edge = mirrored & (_on_border(near, width, height) | (reflected_shape_of(x4[0]) != 0) | seam)
    out["reflections"] = reflections(tables, hits, among(edge), width, height)
    return out


def _on_border(pixels, width, height):
    row = pixels // width
    col = pixels - row * width
    return (row == 0) | (row == height - 1) | (col == 0) | (col == width - 1)


def native_reflections(tables, pixels, files):
    """Native's first reflected ray (origin, direction) at ``pixels``: r = d - 2 (d.n) n,
    origin p + r*eps."""
    d, p, n, _ = native_points(tables, pixels, files)
    r = d - n * (2 * dr.dot(d, n))
    return p + r * tables.epsilon, r


def blocked_at(hits, k, pixels):
    """Whether light k's shadow ray was blocked at ``pixels``."""
    return blocked_bit(dr.gather(mi.UInt64, hits.sig, pixels),
                       [dr.gather(mi.UInt32, m, pixels) for m in hits.more], k)


def primary(tables, files, pixels, width, height):
    """The ``pixels`` (at a shape boundary) whose primary ray is not surely decided as float32
    decided it (numpy flat indices)."""
    if not dr.width(pixels):
        return NO_PIXELS
    slot, which, pixel, near = _pairs(pixels, AROUND4, width, height)
    o, d = tables.primary_rays(pixel)
    unsure = tables.nearest_unsure(o, d, dr.gather(mi.UInt32, files, pixel),
                                   dr.gather(mi.UInt32, files, near))
    return _unsure_pixels(pixels, slot, unsure)


def native_points(tables, pixels, files):
    """Native's primary ray direction, hit point, normal and size (Tables.surface) at
    ``pixels``."""
    o, d = tables.primary_rays(pixels)
    own = dr.gather(mi.UInt32, files, pixels)
    _, p, n, scale = tables.surface(o, d, own, own != NONE)
    return d, p, n, scale


def shadows(tables, scene, hits, k, light, pixels, width, height):
    """The ``pixels`` (at the edge of the shadow of light ``k``, where it matters) whose shadow
    ray is not surely decided as float32 decided it. The candidates are what the shadow rays
    of the pixel and its 8 neighbours hit first, cast again from native's origins where
    float32 found them blocked (as watertight._decide_shadows casts them)."""
    if not dr.width(pixels):
        return NO_PIXELS
    slot, which, pixel, near = _pairs(pixels, AROUND8, width, height)
    was = blocked_at(hits, k, near)
    occluder = _occluders(tables, scene, light, near, hits.files, was)
    _, p, _, _ = native_points(tables, pixel, hits.files)
    to_light = light - p
    dist = dr.norm(to_light)
    l = to_light / dist
    unsure = tables.blocked_unsure(p + l * tables.epsilon, l, dist, blocked_at(hits, k, pixel),
                                   occluder, which == 0)
    return _unsure_pixels(pixels, slot, unsure)


def _occluders(tables, scene, light, pixels, files, active):
    """File index of what native's shadow ray toward ``light`` from each pixel's hit meets first,
    found by float32 from a few roundings off the surface (watertight._decide_shadows' re-cast)."""
    _, p, n, scale = native_points(tables, pixels, files)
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
                             ray_flags=mi.RayFlags.Minimal, coherent=False, active=active)
    found = active & si.is_valid()
    return dr.select(found, tables.file_index(dr.reinterpret_array(mi.UInt32, si.shape),
                                              si.prim_index), NONE)


def reflections(tables, hits, pixels, width, height):
    """The mirror ``pixels`` (whose reflected hit is another shape than a 4-neighbour's, or at
    the image's border) whose first reflected ray (native's) is not surely decided as float32
    decided it."""
    if not dr.width(pixels):
        return NO_PIXELS
    slot, which, pixel, near = _pairs(pixels, AROUND4, width, height)
    o, r = native_reflections(tables, pixel, hits.files)
    # a neighbour without a mirror hit has no say
    says = (reflected_shape_of(dr.gather(mi.UInt64, hits.sig, near)) != INACTIVE) \
        & (dr.gather(mi.UInt32, hits.files, near) != NONE)
    other = dr.select(says, dr.gather(mi.UInt32, hits.reflected, near), NONE)
    unsure = tables.nearest_unsure(o, r, dr.gather(mi.UInt32, hits.reflected, pixel), other)
    return _unsure_pixels(pixels, slot, unsure)
