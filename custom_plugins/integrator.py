"""``ceng2mi_whitted``: RULES.md as a Mitsuba integrator (Blinn-Phong, hard shadows, mirrors).

Parameters: ``max_depth`` (mirror bounces), ``shadow_epsilon``, ``ambient`` and ``background``
(3-vectors, 0..255 scale), ``reflection_miss`` (``background`` or ``black``: what a reflected ray
that hits nothing contributes) and ``lights``: the point lights as a table, one light per
``;``-separated row of six numbers ``x y z r g b`` (position, intensity); ``mistakes``: a
comma-separated list of ids of ceng2mi.diagnose.catalogue whose engine is ``integrator``: the
image a tracer with those mistakes renders (default: none, RULES.md exactly). The switches
branch in Python, so the default kernel is the one without them and each set of mistakes
compiles its own kernel (cached as any other).

It overrides ``render()``: one ray per pixel through the pixel centre, built in double precision
from the ``ceng2mi_camera`` sensor (any other sensor is sampled at pixel centres). The kernel is
specialised to the scene: the light loop is unrolled in Python, there are no shadow rays without
lights and no mirror loop when no material mirrors or the depth is 0; the mirror recursion is one
symbolic ``@dr.syntax`` loop. Scene constants enter the kernel as opaque values, so scenes with
the same structure share one compiled kernel (Dr.Jit's kernel cache, ``DRJIT_CACHE_DIR``).

Precision: Mitsuba casts rays in float32. By default hit points are p = o + t*d in float32 as
well, exact against the double-precision native tracer while the shadow epsilon stays above
about 2e-6 of the scene's size (ceng2mi.render.exactness). Precise mode (``precise_geometry`` set,
which ``ceng2mi.render`` does for scenes below that) recomputes t in double on the primitive
float32 found, carries rays, hit points, normals and shading in double, and keeps ray origins a
few float32 roundings off the surface: exact down to any epsilon above 0.

Materials come from the ``ceng2mi_material`` BSDFs: a table maps each BSDF's registry index to a
row of material arrays, so a hit finds its material through the BSDF pointer, never through shape
identity (Mitsuba may merge shapes or identical BSDFs).
"""

import drjit as dr
import mitsuba as mi

VARIANT = mi.variant()
MATERIAL_FIELDS = ("ambient", "diffuse", "specular", "mirror")
# Precise mode (see _offset): how far a ray origin must be off the surface for float32 to see
# it on the right side, in float32 roundings (2^-24) of the hit point's size (the origin's own
# rounding and Embree's arithmetic around it) and of the hit primitive's largest coordinate
# (the float32 copy of the primitive: each rounded vertex coordinate moves by at most 2^-24 of
# it, the rounded plane along its normal by at most sqrt(3) of that, hence 2). Measured on the
# huge-triangles sweep (128x128, epsilon 1e-3, pass: <= 0.01 % of the pixels off by > 1):
# 0 primitive roundings (|p| alone) passed up to H = 1e4, 0.5 to 4 up to 5.6e4, 16 up to 3.2e4;
# the fewer, the fewer pixels off at all (more than the rounding skips occluders next to the
# surface that the double-precision tracer sees: at H = 1e6, 0.03 % off with 0.5, 0.06 % with
# 2, 5.9 % with 16). 2 is the smallest count the rounding bound covers. Grazing directions
# count as MIN_OFFSET_COSINE at least (so the offset stays bounded).
OFFSET_ULPS = 16.0
PRIMITIVE_ULPS = 2.0
MIN_OFFSET_COSINE = 0.02


def _vec(props, name, default=(0.0, 0.0, 0.0)):
    value = tuple(float(c) for c in props.get(name, list(default)))
    if len(value) != 3:
        raise ValueError(f"ceng2mi_whitted: '{name}' needs 3 values")
    return value


def parse_light_table(text):
    """'x y z r g b; ...' -> [((x, y, z), (r, g, b)), ...]"""
    lights = []
    for row in text.split(";"):
        if not row.strip():
            continue
        values = [float(t) for t in row.split()]
        if len(values) != 6:
            raise ValueError(f"ceng2mi_whitted: a light needs 6 numbers, got '{row.strip()}'")
        lights.append((tuple(values[:3]), tuple(values[3:])))
    return lights


def format_light_table(lights):
    """The inverse of parse_light_table; repr() keeps every double exactly."""
    return "; ".join(" ".join(repr(float(c)) for c in (*pos, *intensity))
                     for pos, intensity in lights)


def check_mistakes(ids):
    """A comma-separated string (or iterable) of mistake ids -> frozenset; an id that is not
    an integrator switch of the catalogue is a ValueError."""
    if isinstance(ids, str) and not ids.strip():
        return frozenset()  # (the default path needs no catalogue)
    from ceng2mi.diagnose.catalogue import CATALOGUE, parse_ids

    found = parse_ids(ids)
    native = sorted(m for m in found if CATALOGUE[m].engine != "integrator")
    if native:
        raise ValueError(f"ceng2mi_whitted: {', '.join(native)}: not an integrator switch "
                         "(only the native variants render it)")
    return found


# watertight.refine decides a pixel's shadow ray again only where its light adds at least this
# much (0..255 scale): a smaller term, lit or not, moves the 8-bit value by at most 1 level.
SHADOW_MATTERS = 0.5

NONE = 0xFFFFFFFF  # (near_edges.NONE: no ray cast)
# refine's shadow record: per 16 lights one UInt32 word, bit k blocked, bit 16 + k matters
LIGHTS_PER_WORD = 16


def _shadow_words(shadows):
    """_shade's per-light (blocked, matters) pairs as refine's UInt32 words."""
    words = []
    for k in range(len(shadows) // 2):
        if k % LIGHTS_PER_WORD == 0:
            words.append(mi.UInt32(0))
        bit = k % LIGHTS_PER_WORD
        words[-1] |= dr.select(shadows[2 * k], mi.UInt32(1 << bit), 0) \
            | dr.select(shadows[2 * k + 1], mi.UInt32(1 << (16 + bit)), 0)
    return words


# backface-culling: how far past a back face a ray is cast again (relative to the distance
# travelled, plus an absolute floor in scene units), and at most how many back faces in a row.
CULL_STEP = 2.0 ** -20
CULL_PASSES = 64


def _largest(v):
    """max(|v.x|, |v.y|, |v.z|): the size float32 rounds a point at."""
    return dr.maximum(dr.maximum(dr.abs(v.x), dr.abs(v.y)), dr.abs(v.z))


class _Tables:
    """Read-only per-render data. A plain object on purpose: @dr.syntax loops would turn
    Dr.Jit arrays held in local variables into loop state."""


class HomeworkIntegrator(mi.SamplingIntegrator):
    def __init__(self, props):
        super().__init__(props)
        self.max_depth = int(props.get("max_depth", 0))
        if self.max_depth < 0:
            raise ValueError("ceng2mi_whitted: 'max_depth' must be >= 0")
        self.shadow_epsilon = float(props.get("shadow_epsilon", 1e-3))
        if self.shadow_epsilon < 0:
            raise ValueError("ceng2mi_whitted: 'shadow_epsilon' must be >= 0")
        self.ambient = _vec(props, "ambient")
        self.background = _vec(props, "background")
        self.reflection_miss = str(props.get("reflection_miss", "background"))
        if self.reflection_miss not in ("background", "black"):
            raise ValueError("ceng2mi_whitted: 'reflection_miss' is 'background' or 'black'")
        self.lights = parse_light_table(str(props.get("lights", "")))
        self.mistakes = check_mistakes(str(props.get("mistakes", "")))
        # Benchmarks only (ceng2mi.bench.kernel): cast the same rays, skip the shading maths.
        self.cast_only = False
        # Precise mode: {shape id: ("mesh", a, b, c) | ("sphere", centre, radius)}, the
        # primitives in double precision (numpy arrays; mesh face k is row k of a, b, c, its
        # vertices a, a + b, a + c). Set by ceng2mi.render for scenes that need it; None: float32.
        self.precise_geometry = None
        # The native tracer's edge decisions for primary, shadow and first mirror rays
        # (watertight.refine): a watertight.Geometry, set by ceng2mi.render for .txt scenes;
        # None: Embree's alone.
        self.watertight = None
        # refine decides only the rays near_edges cannot call surely decided; False: every ray
        # at a boundary (slower, the same image: the tests check it). ``edge_decisions``: which
        # rays it decides (the benchmark and tests measure what each kind costs and fixes).
        self.edge_prefilter = True
        self.edge_decisions = frozenset(("primary", "shadow", "mirror"))
        # How many rays of each kind the last render's refine decided on the host.
        self.edge_counts = {}
        # watertight.refine's re-traced pixels: per light, native's shadow answer at the
        # primary hit (mi.Bool), used in place of the shadow ray's; None: the shadow rays'.
        self.force_shadows = None
        # The same for the first mirror bounce: (use, origin, direction, to_miss) per re-traced
        # pixel, native's reflected ray; None: the reflected rays' own.
        self.force_reflection = None
        # An exact XML export's geometry file (geometry.write_file: the scene file's primitives
        # in double): read at the first render (or by load_geometry), it gives ``watertight``
        # and, with ``precise``, ``precise_geometry``, as ceng2mi.render sets them for a .txt.
        # The path is resolved now, while Mitsuba's file resolver knows the XML's folder.
        self.geometry_file = str(props.get("geometry", ""))
        if self.geometry_file:
            self.geometry_file = str(mi.file_resolver().resolve(self.geometry_file))
        self.precise_file = bool(props.get("precise", False))

    # -- set-up -------------------------------------------------------------------------------
    def load_geometry(self):
        """Read the geometry file (if the XML names one and it is not read yet) into
        ``watertight`` and ``precise_geometry``."""
        if not self.geometry_file:
            return
        from . import geometry

        found = geometry.read_file(self.geometry_file)
        self.geometry_file = ""
        self.watertight = found
        if self.precise_file:
            self.precise_geometry = geometry.precise_tables(found)

    def _materials(self, scene):
        """Our BSDFs in the scene, in material-id order."""
        found = {}
        for shape in scene.shapes():
            bsdf = shape.bsdf()
            if hasattr(bsdf, "material_id"):
                found[bsdf.material_id] = bsdf
        return [found[k] for k in sorted(found)]

    def _tables(self, scene):
        t = _Tables()
        materials = self._materials(scene)
        t.mirrors = any(any(c != 0 for c in m.mirror) for m in materials)
        t.jit = dr.is_jit_v(mi.Float)
        t.hit_id = None  # watertight.refine's record of a hit (set by render while refining)
        t.precise = t.jit and self.precise_geometry is not None
        # The working precision of everything but the Embree/Mitsuba ray casts.
        if t.precise:
            t.Float, t.Color, t.Point, t.Vector = mi.Float64, mi.Color3d, mi.Point3d, mi.Vector3d
        else:
            t.Float, t.Color, t.Point, t.Vector = mi.Float, mi.Color3f, mi.Point3f, mi.Vector3f
        if not t.jit:
            # Scalar: the BSDF object itself is at hand on every hit.
            t.by_id = {m.material_id: m for m in materials}
            t.ambient_light = mi.Color3f(self.ambient)
            t.background = mi.Color3f(self.background)
            t.epsilon = mi.Float(self.shadow_epsilon)
            t.lights = [(mi.Point3f(pos), mi.Color3f(inten)) for pos, inten in self.lights]
            t.max_depth = self.max_depth
            return t
        # Row 0 is a black material for shapes that are not ours (e.g. from foreign XML).
        reg = [dr.reinterpret_array(mi.UInt32, mi.BSDFPtr(m))[0] for m in materials]
        row_of = [0] * (max(reg, default=0) + 1)
        for row, r in enumerate(reg, start=1):
            row_of[r] = row
        t.row_of = mi.UInt32(row_of)
        for name in MATERIAL_FIELDS:
            flat = [0.0, 0.0, 0.0]
            for m in materials:
                flat.extend(getattr(m, name))
            setattr(t, name, t.Float(flat))
        t.phong = t.Float([0.0] + [m.phong for m in materials])
        # Scene constants as opaque values: they do not end up in the kernel's source.
        t.ambient_light = dr.opaque(t.Color, self.ambient)
        t.background = dr.opaque(t.Color, self.background)
        t.epsilon = dr.opaque(t.Float, self.shadow_epsilon)
        t.lights = [(dr.opaque(t.Point, pos), dr.opaque(t.Color, inten))
                    for pos, inten in self.lights]
        t.max_depth = dr.opaque(mi.UInt32, self._depth())
        if self.mistakes & {"sphere-normal-unnormalized", "two-sided-lighting",
                            "backface-culling"}:
            self._shape_tables(scene, t)
        if t.precise:
            self._geometry_tables(scene, t)
        return t

    def _depth(self):
        """The bounce limit: MaxRecursionDepth, one more for mirror-depth-off-by-one."""
        return self.max_depth + ("mirror-depth-off-by-one" in self.mistakes)

    def _shape_tables(self, scene, t):
        """For the normal and culling mistakes: each shape's sphere radius by registry index
        (0: a mesh)."""
        radius = {}
        for shape in scene.shapes():
            reg = dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0]
            sphere = shape.shape_type() == mi.ShapeType.Sphere
            # a sphere's to_world is translate(centre) * scale(radius)
            radius[reg] = float(mi.traverse(shape)["to_world"].matrix[0][0][0]) if sphere else 0.0
        t.sphere_radius = t.Float([radius.get(r, 0.0) for r in range(max(radius, default=0) + 1)])

    def _hit_radius(self, si, hit):
        """The hit sphere's radius, 0 for a triangle."""
        reg = dr.reinterpret_array(mi.UInt32, si.shape)
        return dr.gather(self.t.Float, self.t.sphere_radius, reg, hit)

    def _normal_mistakes(self, si, d, n, hit):
        """The normal as the mistakes compute it (n itself without them)."""
        if "sphere-normal-unnormalized" in self.mistakes:
            radius = self._hit_radius(si, hit)
            n = dr.select(radius > 0, n * radius, n)
        if "two-sided-lighting" in self.mistakes:
            n = dr.select((self._hit_radius(si, hit) == 0) & (dr.dot(n, d) > 0), -n, n)
        return n

    @dr.syntax
    def _cull(self, scene, o, d, maxt, active):
        """backface-culling: (origin, maxt) moved past the triangles a ray o + t*d (t < maxt)
        meets from behind before its first front hit, so that a cast from there finds it."""
        back = mi.Bool(active)
        passes = mi.UInt32(0)
        while back:
            si = scene.ray_intersect(self._ray(o, d, mi.Float(maxt)),
                                     ray_flags=mi.RayFlags.Minimal, coherent=False, active=back)
            back = si.is_valid() & (self._hit_radius(si, back) == 0) & (dr.dot(si.n, d) > 0)
            step = self.t.Float(si.t) * (1.0 + CULL_STEP) + CULL_STEP
            o = dr.select(back, o + d * step, o)
            maxt = dr.select(back, maxt - step, maxt)
            passes += 1
            back &= passes < CULL_PASSES
        return o, maxt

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
            reg = dr.reinterpret_array(mi.UInt32, mi.ShapePtr(shape))[0]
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

    # -- per hit ------------------------------------------------------------------------------
    def _ray(self, o, d, maxt=dr.inf):
        """The float32 ray Mitsuba casts (5 arguments: a third alone would be the time)."""
        return mi.Ray3f(mi.Point3f(o), mi.Vector3f(d), maxt, 0.0, mi.Color0f())

    def _material(self, si, active):
        """(ka, kd, ks, phong, km) of the hit's material."""
        t = self.t
        if not t.jit:
            # (si.bsdf() of a miss would dereference a null shape)
            m = t.by_id.get(getattr(si.bsdf(), "material_id", None)) if active else None
            if m is None:
                z = mi.Color3f(0.0)
                return z, z, z, mi.Float(1.0), z
            return (mi.Color3f(m.ambient), mi.Color3f(m.diffuse), mi.Color3f(m.specular),
                    mi.Float(m.phong), mi.Color3f(m.mirror))
        row = dr.gather(mi.UInt32, t.row_of, dr.reinterpret_array(mi.UInt32, si.bsdf()), active)
        return (dr.gather(t.Color, t.ambient, row, active),
                dr.gather(t.Color, t.diffuse, row, active),
                dr.gather(t.Color, t.specular, row, active),
                dr.gather(t.Float, t.phong, row, active),
                dr.gather(t.Color, t.mirror, row, active))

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
        oc = o - centre
        qa, qb = dr.dot(d, d), dr.dot(d, oc)
        qc = dr.dot(oc, oc) - radius * radius
        root = dr.sqrt(dr.maximum(qb * qb - qa * qc, 0.0))
        t1 = (-qb - root) / qa
        t_sph = dr.select(t1 > 0, t1, (-qb + root) / qa)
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

    def _shade(self, scene, d, p, n, scale, mat, active, shadows=None):
        """RULES.md's colour at a hit, without the mirror term. ``shadows``: a list that gets
        each light's shadow result (primary hits: watertight.refine's shadow edges)."""
        t = self.t
        ka, kd, ks, phong, _ = mat
        wo = -d
        colour = t.Color(0.0) if self.cast_only else ka * t.ambient_light
        m = self.mistakes
        if "ambient-missing" in m:
            colour = t.Color(0.0)
        ambient, blocked_any = colour, mi.Bool(False)  # (one-shadow-all-lights)
        if "ambient-per-light" in m:
            colour = colour * len(t.lights)
        for k, (light_pos, intensity) in enumerate(t.lights):  # unrolled: one shadow ray per light
            to_light = light_pos - p
            dist2 = dr.squared_norm(to_light)
            dist = dr.sqrt(dist2)
            l = to_light / dist
            eps = self._offset(p, n, scale, l)
            origin, maxt = p + l * eps, dist - (eps - t.epsilon)
            if "shadow-offset-normal" in m:
                origin, maxt = p + n * self._offset(p, n, scale, n), dist
            if "shadow-beyond-light" in m:
                maxt = t.Float(dr.inf)
            if "backface-culling" in m:
                origin, maxt = self._cull(scene, origin, l, maxt, active)
            blocked = scene.ray_test(self._ray(origin, l, mi.Float(maxt)), active)
            if shadows is not None and self.force_shadows is not None:
                blocked = self.force_shadows[k]
            lit = active & ~blocked
            blocked_any |= active & blocked
            if self.cast_only:
                colour = dr.select(lit, colour + 1.0, colour)
                continue
            if "light-dir-unnormalized" in m:
                l = to_light
            h = dr.normalize(l + wo)
            if "half-vector-unnormalized" in m:
                h = l + wo
            n_dot_l = dr.maximum(0.0, dr.dot(n, l))
            n_dot_h = dr.maximum(0.0, dr.dot(n, h))
            if "phong-reflection-vector" in m:  # r = reflect(-l, n); (r.v) with v = wo
                n_dot_h = dr.maximum(0.0, dr.dot(2.0 * dr.dot(n, l) * n - l, wo))
            # pow(x, phong) with C's pow(0, 0) = 1 and pow(0, p > 0) = 0.
            spec = dr.select(phong == 0, 1.0,
                             dr.select(n_dot_h > 0, dr.exp2(dr.log2(n_dot_h) * phong), 0.0))
            if "specular-gated" in m:
                spec = dr.select(n_dot_l > 0, spec, 0.0)
            term = (intensity / (dist if "inverse-distance" in m else dist2)
                    * (kd * n_dot_l + ks * spec))
            if "clamp-per-light" in m:
                term = dr.minimum(term, 255.0)
            colour = dr.select(lit, colour + term, colour)
            if shadows is not None:  # blocked, and whether the light adds half a level or more
                shadows.extend((active & blocked, active & (dr.max(term) >= SHADOW_MATTERS)))
        if "one-shadow-all-lights" in m:
            colour = dr.select(blocked_any, ambient, colour)
        return colour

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
        size = dr.maximum(OFFSET_ULPS * _largest(p), PRIMITIVE_ULPS * scale)
        cosine = dr.maximum(dr.abs(dr.dot(n, direction)), MIN_OFFSET_COSINE)
        return dr.maximum(t.epsilon, 2.0 ** -24 * size / cosine)

    def _reflect(self, d, p, n, scale):
        """The mirror ray: origin p + r*eps, direction r = d - 2 (d.n) n."""
        r = d - 2.0 * dr.dot(d, n) * n
        if "reflection-offset-normal" in self.mistakes:
            return p + n * self._offset(p, n, scale, n), r
        return p + r * self._offset(p, n, scale, r), r

    def _bounce(self, scene, o, d, active, record=None):
        """One reflected ray: (contribution, km, next origin, next direction, hit); ``record``:
        a list that gets the hit (shape, primitive, valid)."""
        maxt = dr.inf
        if "backface-culling" in self.mistakes:
            o, maxt = self._cull(scene, o, d, self.t.Float(dr.inf), active)
        si = scene.ray_intersect(self._ray(o, d, mi.Float(maxt)), ray_flags=mi.RayFlags.Minimal,
                                 coherent=False, active=active)
        hit = active & si.is_valid()
        if record is not None:
            record.extend((si.shape, si.prim_index, hit))
        mat = self._material(si, hit)
        if "ambient-missing-in-reflections" in self.mistakes:
            mat = (self.t.Color(0.0),) + mat[1:]
        p, n, scale = self._surface(o, d, si, hit)
        local = self._shade(scene, d, p, n, scale, mat, hit)
        miss = self.t.background if self.reflection_miss == "background" else self.t.Color(0.0)
        if "reflection-miss-black" in self.mistakes:
            miss = self.t.Color(0.0)
        contribution = dr.select(hit, local, dr.select(active, miss, 0.0))
        o, d = self._reflect(d, p, n, scale)
        return contribution, mat[4], o, d, hit

    def _hit_id(self, shape, prim, valid):
        """What refine records of a hit (``t.hit_id``; NONE when nothing refines)."""
        return self.t.hit_id(shape, prim, valid) if self.t.hit_id else mi.UInt32(NONE)

    @dr.syntax
    def _mirror_loop(self, scene, o, d, colour, throughput, active, depth=1):
        """The mirror bounces from bounce ``depth`` on: (colour, what bounce 1 hit as
        ``t.hit_id`` records it, for watertight.refine; NONE where no bounce was cast)."""
        depth = mi.UInt32(depth)
        first_hit = dr.full(mi.UInt32, NONE, dr.width(active))
        while active:
            found = []
            contribution, km, o, d, hit = self._bounce(scene, o, d, active, found)
            first_hit = dr.select(active & (depth == 1), self._hit_id(*found), first_hit)
            colour += throughput * contribution
            throughput *= km
            depth += 1
            active = hit & dr.any(km != 0) & (depth <= self.t.max_depth)
        return colour, first_hit

    def trace(self, scene, o, d):
        """The colour seen along primary rays o + t*d (0..255 scale, unclamped)."""
        t = self.t
        maxt = dr.inf
        if "backface-culling" in self.mistakes:
            o, maxt = self._cull(scene, o, d, t.Float(dr.inf),
                                 dr.full(mi.Bool, True, dr.width(d)))
        si = scene.ray_intersect(self._ray(o, d, mi.Float(maxt)), ray_flags=mi.RayFlags.Minimal,
                                 coherent=True)
        hit = si.is_valid()
        # for watertight.refine, packed right away (few values stay live across the later
        # ray casts): the primary hit, and per light its shadow result and weight
        self.primary_hit = self._hit_id(si.shape, si.prim_index, hit)
        shadows = [] if t.hit_id else None
        mat = self._material(si, hit)
        p, n, scale = self._surface(o, d, si, hit)
        colour = dr.select(hit, self._shade(scene, d, p, n, scale, mat, hit, shadows),
                           t.background)
        self.shadow_words = _shadow_words(shadows or [])
        if t.mirrors and self._depth() > 0:
            km = mat[4]
            active = hit & dr.any(km != 0)
            o2, d2 = self._reflect(d, p, n, scale)
            if "clamp-per-bounce" in self.mistakes:
                return self._clamped_bounces(scene, o2, d2, colour, t.Color(km), active)
            if self.force_reflection is not None:
                return self._forced_bounces(scene, o2, d2, colour, t.Color(km), active)
            colour, self.first_hit = self._mirror_loop(scene, o2, d2, colour, t.Color(km), active)
        if "clamp-per-bounce" in self.mistakes:
            colour = dr.clip(colour, 0.0, 255.0)
        return colour

    def _forced_bounces(self, scene, o, d, colour, throughput, active):
        """The mirror bounces of watertight.refine's re-traced pixels: the first reflected ray
        is native's where ``force_reflection`` says so."""
        use, fo, fd, to_miss = self.force_reflection
        o, d = dr.select(use, self.t.Point(fo), o), dr.select(use, self.t.Vector(fd), d)
        miss = self.t.background if self.reflection_miss == "background" else self.t.Color(0.0)
        colour = dr.select(active & to_miss, colour + throughput * miss, colour)
        return self._mirror_loop(scene, o, d, colour, throughput, active & ~to_miss)[0]

    def _clamped_bounces(self, scene, o, d, colour, km, active):
        """clamp-per-bounce: every ray's colour clamped to 0..255 before the mirror above it
        weighs it: c_k = clamp(local_k + km_k * c_(k+1)). Nested, so the bounces are unrolled
        (up to the depth limit) and combined from the deepest one back."""
        layers = []
        for _ in range(self._depth()):
            contribution, km_k, o, d, hit = self._bounce(scene, o, d, active)
            layers.append((contribution, km_k))
            active = hit & dr.any(km_k != 0)
        below = self.t.Color(0.0)
        for contribution, km_k in reversed(layers):
            below = dr.clip(contribution + km_k * below, 0.0, 255.0)
        return dr.clip(colour + km * below, 0.0, 255.0)

    # -- rays ---------------------------------------------------------------------------------
    def _primary_rays(self, sensor, width, height):
        """(origin, direction) of every pixel's centre ray, row 0 at the top, computed in
        double precision (and kept in double in precise mode)."""
        t = self.t
        idx = dr.arange(mi.UInt32, width * height)
        # opaque: one compiled kernel serves every resolution
        row = idx // dr.opaque(mi.UInt32, width)
        col = idx - row * dr.opaque(mi.UInt32, width)
        if not hasattr(sensor, "pixel_geometry"):
            pos = mi.Point2f((mi.Float(col) + 0.5) / width, (mi.Float(row) + 0.5) / height)
            ray, _ = sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5))
            return t.Point(ray.o), t.Vector(ray.d)
        if self.mistakes:
            width32, height32 = dr.opaque(mi.UInt32, width), dr.opaque(mi.UInt32, height)
            if "image-mirrored" in self.mistakes:
                col = width32 - 1 - col
            if "image-flipped" in self.mistakes:
                row = height32 - 1 - row
        e, q, du, dv = sensor.pixel_geometry(self.mistakes)
        half = 0.0 if "no-pixel-half" in self.mistakes else 0.5
        fi = mi.Float64(col) + half
        fj = mi.Float64(row) + half
        e64 = dr.opaque(mi.Point3d, e)
        s = dr.opaque(mi.Point3d, q) + fi * dr.opaque(mi.Vector3d, du) \
            - fj * dr.opaque(mi.Vector3d, dv)
        return t.Point(e64), t.Vector(dr.normalize(s - e64))

    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
        if isinstance(sensor, int):
            sensor = scene.sensors()[sensor]
        width, height = (int(c) for c in sensor.film().size())
        self.load_geometry()
        self.t = self._tables(scene)
        try:
            if self.t.jit:
                self.first_hit = None
                refining = self.watertight is not None and not self.mistakes
                if refining:
                    from . import watertight

                    self.t.hit_id = watertight.tables(self, scene).hit_id
                colour = self.trace(scene, *self._primary_rays(sensor, width, height))
                if "round-not-truncate" in self.mistakes:  # floor(c + 0.5) once truncated
                    colour = colour + 0.5
                if "no-clamp" in self.mistakes:  # the 8-bit cast of an int wraps modulo 256
                    colour = colour - 256.0 * dr.floor(colour / 256.0)
                image = mi.TensorXf(dr.ravel(mi.Color3f(colour)), shape=(height, width, 3))
                # Variant images (diagnose) keep Embree's edges: their rays are not the
                # native tracer's, and a mistake changes far more pixels than an edge does.
                if refining:
                    hits = watertight.packed_hits(self)
                    dr.eval(image, *hits.arrays())
                    image = watertight.refine(self, scene, image, hits, width, height)
                if evaluate:
                    dr.eval(image)
                return image
            return self._render_scalar(scene, sensor, width, height)
        finally:
            del self.t
            self.first_hit = None

    def _render_scalar(self, scene, sensor, width, height):
        import numpy as np

        out = np.zeros((height, width, 3), dtype=np.float32)
        geometry = sensor.pixel_geometry() if hasattr(sensor, "pixel_geometry") else None
        for j in range(height):
            for i in range(width):
                if geometry:
                    e, q, du, dv = geometry
                    s = [q[k] + (i + 0.5) * du[k] - (j + 0.5) * dv[k] for k in range(3)]
                    d = [s[k] - e[k] for k in range(3)]
                    norm = sum(c * c for c in d) ** 0.5
                    o, d = mi.Point3f(e), mi.Vector3f([c / norm for c in d])
                else:
                    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f((i + 0.5) / width,
                                                                    (j + 0.5) / height),
                                               mi.Point2f(0.5))
                    o, d = ray.o, ray.d
                out[j, i] = self.trace(scene, o, d)
        return mi.TensorXf(out)

    def sample(self, scene, sampler, ray, medium=None, active=True):
        # For callers that drive the integrator through Mitsuba's own film path.
        self.t = self._tables(scene)
        try:
            colour = self.trace(scene, self.t.Point(ray.o), self.t.Vector(ray.d))
        finally:
            del self.t
        return mi.Color3f(colour), mi.Bool(True), []

    def traverse(self, callback):
        pass

    def to_string(self):
        return (f"HomeworkIntegrator[max_depth={self.max_depth}, "
                f"shadow_epsilon={self.shadow_epsilon}, lights={len(self.lights)}, "
                f"reflection_miss={self.reflection_miss}, "
                f"mistakes={','.join(sorted(self.mistakes)) or 'none'}]")


mi.register_integrator("ceng2mi_whitted", lambda props: HomeworkIntegrator(props))
