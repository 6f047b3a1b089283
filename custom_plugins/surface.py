"""Where a ray hit and how it leaves: the hit point, normal and size (``_surface``), and the
offset a ray leaving it starts at (``_offset``), in float32 or, in precise mode, in double
(t recomputed on the hit primitive with native's formulas). A mixin of HomeworkIntegrator."""

import drjit as dr
import mitsuba as mi

from .formulas import ray_offset, sphere_roots
from .tables import registry_index


def _largest(v):
    """max(|v.x|, |v.y|, |v.z|): the size float32 rounds a point at."""
    return dr.maximum(dr.maximum(dr.abs(v.x), dr.abs(v.y)), dr.abs(v.z))



class Surfaces:
    def _geometry_tables(self, scene, t):
        """Double-precision copies of the primitives (from ``precise_geometry``), found from a
        hit through the shape's registry index and the primitive index."""
        import numpy as np

        kinds, bases = {}, {}
        tri_a, tri_b, tri_c, sph_c, sph_r = [], [], [], [], []
        n_tri = n_sph = 0
        for shape in scene.shapes():
            entry = self.precise_geometry.get(shape.id())
            if entry is None:
                continue
            reg = registry_index(mi.ShapePtr(shape))
            if entry[0] == "mesh":
                _, a, b, c = entry
                kinds[reg], bases[reg] = 1, n_tri
                tri_a.append(a), tri_b.append(b), tri_c.append(c)
                n_tri += len(a)
            else:
                _, centre, radius = entry
                kinds[reg], bases[reg] = 2, n_sph
                sph_c.append(np.asarray(centre, dtype=np.float64).reshape(1, 3))
                sph_r.append(float(radius))
                n_sph += 1
        size = max(kinds, default=0) + 1
        t.shape_kind = mi.UInt32([kinds.get(r, 0) for r in range(size)])
        t.shape_base = mi.UInt32([bases.get(r, 0) for r in range(size)])

        def flat(parts):
            return mi.Float64(np.concatenate(parts).ravel() if parts else np.zeros(3))

        t.tri_a, t.tri_b, t.tri_c = flat(tri_a), flat(tri_b), flat(tri_c)
        t.sph_c = flat(sph_c)
        t.sph_r = mi.Float64(sph_r if sph_r else [1.0])

    def _surface(self, o, d, si, hit):
        """(p, n, scale) at a hit. float32: p = o + t*d as the native tracer, Mitsuba's normal.
        Precise: t recomputed in double on the hit primitive with the native tracer's formulas,
        so p carries double precision into the shadow and mirror rays (float32 only decides
        which primitive is hit and whether a shadow ray is blocked). ``scale``: the size float32
        rounds the hit primitive at (its largest coordinate; see _offset), None in float32."""
        t = self.t
        if not t.precise:
            return o + si.t * d, self._normal_mistakes(si, d, si.n, hit), None
        reg = dr.reinterpret_array(mi.UInt32, si.shape)
        kind = dr.gather(mi.UInt32, t.shape_kind, reg, hit)
        idx = dr.gather(mi.UInt32, t.shape_base, reg, hit) + si.prim_index
        tri, sph = hit & (kind == 1), hit & (kind == 2)
        # triangle (Moller-Trumbore, vertices a, a + b, a + c in file order)
        a = dr.gather(mi.Point3d, t.tri_a, idx, tri)
        b = dr.gather(mi.Vector3d, t.tri_b, idx, tri)
        c = dr.gather(mi.Vector3d, t.tri_c, idx, tri)
        qvec = dr.cross(o - a, b)
        t_tri = dr.dot(c, qvec) / dr.dot(b, dr.cross(d, c))
        # sphere (the smallest positive root)
        centre = dr.gather(mi.Point3d, t.sph_c, idx, sph)
        radius = dr.gather(mi.Float64, t.sph_r, idx, sph)
        t1, t2, _, _, _, _ = sphere_roots(dr.dot, dr.sqrt, dr.maximum, o, d, centre, radius)
        t_sph = dr.select(t1 > 0, t1, t2)
        t32 = mi.Float64(si.t)
        t64 = dr.select(tri, t_tri, dr.select(sph, t_sph, t32))
        t64 = dr.select(dr.isfinite(t64) & (t64 > 0), t64, t32)
        p = o + d * t64
        n = dr.select(tri, dr.normalize(dr.cross(b, c)),
                      dr.select(sph, (p - centre) / radius, mi.Vector3d(si.n)))
        # The float32 copy Embree tests a ray against: the triangle's vertices, each coordinate
        # rounded by up to 2^-24 of itself (the rounded plane moves by up to sqrt(3) of that
        # anywhere on the triangle, however near p is to the camera); the sphere's centre and
        # radius.
        scale_tri = dr.maximum(_largest(a), dr.maximum(_largest(a + b), _largest(a + c)))
        scale_sph = _largest(centre) + radius
        scale = dr.select(tri, scale_tri, dr.select(sph, scale_sph, 0.0))
        return p, self._normal_mistakes(si, d, n, hit), scale

    def _offset(self, p, n, scale, direction):
        """The epsilon a ray leaving the surface at p along ``direction`` starts at.

        RULES.md: the shadow epsilon. In precise mode p is exact, but the ray Mitsuba casts
        starts at p + eps*direction rounded to float32 and is tested against the float32 copy
        of the surface, so where eps*|n.direction| is within a few float32 roundings the
        origin can land on the wrong side of that copy (acne the double-precision tracer never
        has). Those roundings are of the larger of |p| (the origin) and ``scale`` (the hit
        primitive's own largest coordinate, from _surface): a huge triangle's float32 plane is
        off by its far vertices' rounding even at a p near the camera, where |p| alone would
        size the offset thousands of times too small (the huge-triangles sweep,
        docs/bench.md). There the origin moves out to that many roundings off the surface
        (the shadow ray shortened to keep its far end): what double precision gives for any
        epsilon the scene format can mean. Bounded: at most 1 / MIN_OFFSET_COSINE times
        OFFSET_ULPS float32 steps of |p| or PRIMITIVE_ULPS steps of the primitive's size, and
        exactly the epsilon wherever the epsilon is above that (in a compact scene 2 steps of a
        primitive rarely pass 16 of its hit points: the epsilon sweep's precise images came
        out identical)."""
        t = self.t
        if not t.precise:
            return t.epsilon
        return ray_offset(dr.maximum, t.epsilon, _largest(p), scale,
                          dr.abs(dr.dot(n, direction)))

