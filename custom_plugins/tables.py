"""The scene's primitives as Dr.Jit arrays, and native's tests on them with margins: what
near_edges' kernels test boundary rays with.

``Tables`` (built once per scene from a geometry.Geometry): the primitives in file order (corner
indices, a sphere's radius, the vertices in double), the native camera, and per id the render
kernel records (``Tables.hit_id``) its file index and its shape. ``Tables.test`` is native's
test (the sheared edge functions of formulas, Moller-Trumbore's t, the smaller positive sphere
root) with margins: "surely hit", "surely missed", every edge function beyond CLEAR_EDGE of
native's rounding bound (the host, host_tests, looks near edges only within 1e6 of it), every
t beyond CLEAR_T of the sizes it is computed from.
"""

import functools

import drjit as dr
import mitsuba as mi
import numpy as np

from .boxes import BoxGrid, BoxSweep
from .formulas import (EDGE_ROUNDING, EDGES, MISS, NONE, beside, edge_function, sheared,
                       sphere_roots)
from .kernel_cuts import kernel_inputs, kernel_outputs

# Just outside refine's own band (1e6 roundings: it looks for triangles across an edge there):
# this kernel's edge functions and refine's differ by well under one rounding bound.
CLEAR_EDGE = 1.1e6
CLEAR_T = 1e-9
# near_own_edge: how near an edge of the triangle it hit a primary ray must pass to be looked at
# although no neighbour hits another shape (Embree's float32 ray and vertices are each off by
# about one rounding of their size).
EDGE_ROUNDINGS = 64


class Tables:
    """A scene's primitives for the in-kernel tests (Dr.Jit arrays), from geometry.Geometry."""

    def __init__(self, geometry, scene):
        count = int(geometry.starts[-1])
        kind, corners, obj = geometry.corners(np.arange(count, dtype=np.int64))
        self.corner = mi.UInt32(corners.astype(np.uint32).ravel())
        self.radius = mi.Float64(np.where(kind == 1, geometry.radius[obj], 0.0))
        self.vertices = mi.Float64(geometry.vertices.ravel())
        self.shift = _point(geometry.shift)
        # Every primitive of the scene's shapes gets an id (its shape's offset + its index):
        # what the render kernel records per ray (Tables.hit_id); per id its file index and
        # its object (1, 2, ...: the file's #Sphere, #Triangle or #Mesh it is part of; a
        # Mitsuba shape holds every triangle of a material, a floor and a tile over it alike).
        offsets, file_of, at = {}, [], 0
        # per file index: whether its material mirrors (where native's chain of bounces goes on)
        self.mirror_file = np.zeros(max(count, 1), dtype=bool)
        for shape in scene.shapes():
            if shape.id() not in geometry.by_shape:
                continue
            n = shape.primitive_count()
            offsets[registry_index(mi.ShapePtr(shape))] = at
            file_of.append(geometry.file_index(shape.id(), np.arange(n, dtype=np.int64)))
            self.mirror_file[file_of[-1]] = any(c != 0 for c in getattr(shape.bsdf(), "mirror", ()))
            at += n
        if at >= MISS:
            raise ValueError("ceng2mi_whitted: too many primitives for the edge decisions")
        table = np.full(max(offsets, default=0) + 1, NONE, dtype=np.uint32)
        for reg, offset in offsets.items():
            table[reg] = offset
        self.shape_offset = mi.UInt32(table)
        # (the table's size and the id count as kernel inputs, not literals: one compiled
        # kernel, the render's included, for every scene of the same structure)
        self.registered = dr.opaque(mi.UInt32, len(table))
        # (a last entry for MISS and NONE, clamped there: no file index, object 0)
        self.file_np = np.concatenate(file_of + [[-1]]).astype(np.int32)
        self.file_of = mi.UInt32(self.file_np.view(np.uint32))
        objects = geometry.object_of(self.file_np[:-1]) + 1
        self.object_np = np.concatenate([objects, [0]]).astype(np.uint32)
        self.object_of = mi.UInt32(self.object_np)
        self.count = at
        # per file index its object, as object_of per id (a last entry, object 0, for NONE)
        self.file_object = mi.UInt32(np.concatenate(
            [geometry.object_of(np.arange(count)) + 1, [0]]).astype(np.uint32))
        self.file_count = dr.opaque(mi.UInt32, count)
        self.last_entry = dr.opaque(mi.UInt32, at)
        self.light_table = mi.Float64(np.asarray(geometry.lights, dtype=np.float64).ravel())
        self.lights = geometry.lights
        self.light_surfaces = None  # lights_on_surfaces.LightSurfaces, built at the first use
        self.across = None  # edge_passes.AcrossEdges, built at the first use
        self.epsilon = dr.opaque(mi.Float64, geometry.epsilon)
        self._camera(geometry)

    def _camera(self, geometry):
        """The native camera (geometry.camera_frame, numpy, once) as kernel constants."""
        e, u, v, q, span = geometry.camera_frame()
        # opaque: kernel inputs, not literals, so another resolution or camera reuses the kernels
        self.span = [dr.opaque(mi.Float64, float(x)) for x in span]
        self.width = dr.opaque(mi.UInt32, geometry.camera.width)
        self.height = dr.opaque(mi.UInt32, geometry.camera.height)
        self.e, self.u, self.v, self.q = (_point(x) for x in (e, u, v, q))

    def hit_id(self, shape, prim, valid):
        """The id the render kernel records of a hit (shape pointer, primitive index, valid):
        MISS for a miss (or a shape that is not the scene's)."""
        reg = dr.reinterpret_array(mi.UInt32, shape)
        inside = valid & (reg < self.registered)
        offset = dr.gather(mi.UInt32, self.shape_offset, reg, inside)
        return dr.select(inside & (offset != NONE), offset + prim, MISS)

    def _entry(self, ids):
        return dr.minimum(ids, self.last_entry)

    def file_index(self, ids):
        """The file index of recorded hits (NONE: a miss, or no bounce)."""
        return dr.gather(mi.UInt32, self.file_of, self._entry(ids))

    def object(self, ids):
        """The file's object (1, 2, ...; 0: a miss) of recorded hits."""
        return dr.gather(mi.UInt32, self.object_of, self._entry(ids))

    def object_of_file(self, f):
        """The file's object (1, 2, ...; 0: NONE) of file indices."""
        return dr.gather(mi.UInt32, self.file_object, dr.minimum(f, self.file_count))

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

    @functools.cached_property
    def boxes(self):
        """(low, high) corners of every primitive's box in file order ((N, 3) numpy each), in
        one kernel at the first use."""
        every = dr.arange(mi.UInt32, dr.width(self.radius)) + dr.opaque(mi.UInt32, 0)
        a, b, c, radius = self.primitive(every, True)
        lo = dr.minimum(a, dr.minimum(b, c)) - radius
        hi = dr.maximum(a, dr.maximum(b, c)) + radius
        dr.eval(lo, hi)
        return tuple(np.stack([np.asarray(v[k]) for k in range(3)], axis=1) for v in (lo, hi))

    @functools.cached_property
    def box_grid(self):
        """The boxes in a grid (boxes.BoxGrid), for the points' queries (host_tests._touching)."""
        return BoxGrid(*self.boxes)

    @functools.cached_property
    def box_sweep(self):
        """The boxes sorted (boxes.BoxSweep), for the queries with a reach (_touching's)."""
        return BoxSweep(*self.boxes)

    def surface(self, o, d, f, active):
        """(t, p, n, scale) of native's hit of primitive ``f`` along o + t*d: Moller-Trumbore's
        t or the smaller positive root, p = o + t*d, the normal, and the primitive's size that
        float32 rounds it at (integrator._surface). A kernel of its own (kernel_cuts)."""
        o, d, f, active = kernel_inputs(o, d, f, active)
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
        return kernel_outputs(t, p, n, scale)

    def near_own_edge(self, o, d, own):
        """Per ray o + t*d: whether it passes within EDGE_ROUNDINGS float32 roundings of an
        edge of the triangle float32 hit (``own``, a file index): there Embree may have taken
        the triangle across the edge, which inside one shape (a mesh's flat-shaded faces) is no
        shape boundary."""
        o, d, own = kernel_inputs(o, d, own)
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
        return kernel_outputs(hit & (radius == 0) & near)[0]

    def test(self, o, d, f, active):
        """Native's test of primitive ``f`` against o + t*d, with margins: (t, surely hit at
        that t, surely missed, t's uncertainty). A kernel of its own (kernel_cuts)."""
        o, d, f, active = kernel_inputs(o, d, f, active)
        a, b, c, radius = self.primitive(f, active)
        sphere = radius > 0
        t_tri, hit_tri, miss_tri, err_tri = _triangle(o, d, a, b, c)
        t_sph, hit_sph, miss_sph, err_sph = _sphere_margins(o, d, a, radius)
        return kernel_outputs(dr.select(sphere, t_sph, t_tri),
                               active & dr.select(sphere, hit_sph, hit_tri),
                               ~active | dr.select(sphere, miss_sph, miss_tri),
                               dr.select(sphere, err_sph, err_tri))

    def nearest_unsure(self, o, d, own, slot, other, own_test=None):
        """Per ray o + t*d (float32's hit ``own``, a file index; NONE: none): whether native's
        nearest hit of it might not be ``own`` for what its candidates know: ``own`` not surely
        hit, or a candidate (``other``, of the ray ``slot``; NONE: no say) not surely missed
        nor surely farther. Only the candidates that say anything are tested (a fifth of
        them at a boundary: most neighbours hit the same primitive). Also the (ray, candidate)
        pairs where the ray surely passes outside a triangle of another object than its own
        hit, whose plane it crosses surely before that hit and beside the triangle
        (formulas.beside): what lies across that triangle's edges may be a sliver no candidate
        names (edge_passes.NearestRays); and ``own``'s test, for another call on the same rays
        (``own_test``)."""
        has_own = own != NONE
        if own_test is None:
            own_test = self.test(o, d, own, has_own)
        t0, hit0, _, err0 = own_test
        unsure = has_own & ~hit0
        says = dr.compress((other != NONE) & (other != dr.gather(mi.UInt32, own, slot)))
        if not dr.width(says):
            return unsure, (says, says), own_test
        ray, of = dr.gather(mi.UInt32, slot, says), dr.gather(mi.UInt32, other, says)
        ray_o, ray_d = dr.gather(type(o), o, ray), dr.gather(type(d), d, ray)
        t, hit, miss, err = self.test(ray_o, ray_d, of, mi.Bool(True))
        own_t, own_err = dr.gather(mi.Float64, t0, ray), dr.gather(mi.Float64, err0, ray)
        ray_has_own = dr.gather(mi.Bool, has_own, ray)
        farther = ray_has_own & hit & (t > own_t + own_err + err)
        dr.scatter(unsure, True, ray, ~(miss | farther))
        mine = self.object_of_file(dr.gather(mi.UInt32, own, ray))
        a, b, c, radius = self.primitive(of, True)
        before = miss & (t > err) & (~ray_has_own | (t < own_t - own_err - err)) \
            & (self.object_of_file(of) != mine) & (radius == 0) \
            & beside(dr.dot, dr.maximum, ray_o + ray_d * t, a, b, c)
        passed = dr.compress(before)
        return unsure, (dr.gather(mi.UInt32, ray, passed), dr.gather(mi.UInt32, of, passed)), \
            own_test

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


def registry_index(pointer):
    """The registry index of a Mitsuba object (a ShapePtr or BSDFPtr of one): what a pointer
    array holds in a kernel, and so the key of every per-shape table."""
    return dr.reinterpret_array(mi.UInt32, pointer)[0]


def _point(x):
    """A 3-vector of doubles as a kernel constant (opaque: not in the kernel's source)."""
    return dr.opaque(mi.Point3d, tuple(float(c) for c in x))


def _largest(v):
    return dr.maximum(dr.maximum(dr.abs(v.x), dr.abs(v.y)), dr.abs(v.z))


def _pick(v, k):
    """Component k (per ray) of a 3-vector."""
    return dr.select(k == 0, v.x, dr.select(k == 1, v.y, v.z))


def _triangle(o, d, a, b, c):
    """host_tests.triangle_t's shear test with margins: (Moller-Trumbore t, surely hit, surely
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
        return sheared(_pick(v, kz) - _pick(o, kz), _pick(v, kx) - _pick(o, kx),
                       _pick(v, ky) - _pick(o, ky), sx, sy, dr.abs)

    proj = [project(v) for v in (a, b, c)]
    positive, negative = mi.Bool(True), mi.Bool(True)
    some_pos, some_neg = mi.Bool(False), mi.Bool(False)
    for i, j in EDGES:
        e, size = edge_function(proj[i], proj[j])
        clear = CLEAR_EDGE * EDGE_ROUNDING * size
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
    """host_tests.sphere_t in Dr.Jit: (t, the two roots, the discriminant, its scale, t's
    uncertainty)."""
    t1, t2, disc, sq, qa, qb = sphere_roots(dr.dot, dr.sqrt, dr.maximum, o, d, centre, radius)
    oc = o - centre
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


