"""``ceng2mi_whitted``: RULES.md as a Mitsuba integrator (Blinn-Phong, hard shadows, mirrors).

Parameters: ``max_depth`` (mirror bounces), ``shadow_epsilon``, ``ambient`` and ``background``
(3-vectors, 0..255 scale), ``reflection_miss`` (``background`` or ``black``: what a reflected ray
that hits nothing contributes) and ``lights``: the point lights as a table, one light per
``;``-separated row of six numbers ``x y z r g b`` (position, intensity); ``mistakes``: a
comma-separated list of ids of ceng2mi.diagnose.catalogue whose engine is ``integrator``: the
image a tracer with those mistakes renders (default: none, RULES.md exactly). The kernel without
mistakes has none of them; with any on, every switch is an opaque flag in one kernel that all
sets share (mistake_switches).

It overrides ``render()``: one ray per pixel through the pixel centre, built in double precision
from the ``ceng2mi_camera`` sensor (any other sensor is sampled at pixel centres). The kernel is
specialised to the scene: the light loop is unrolled in Python, there are no shadow rays without
lights and no mirror loop when no material mirrors or the depth is 0; with mirrors, the primary
ray and its bounces are one symbolic loop (``dr.while_loop``: one copy of a hit's code). Scene
constants enter the kernel as opaque values, so scenes with the same structure share one compiled
kernel (Dr.Jit's kernel cache, ``DRJIT_CACHE_DIR``).

Precision: Mitsuba casts rays in float32. By default hit points are p = o + t*d in float32 as
well, exact against the double-precision native tracer while the shadow epsilon stays above
about 2e-6 of the scene's size (ceng2mi.render.exactness). Precise mode (``precise_geometry`` set,
which ``ceng2mi.render`` does for scenes below that) recomputes t in double on the primitive
float32 found, carries rays, hit points, normals and shading in double, and keeps ray origins a
few float32 roundings off the surface: exact down to any epsilon above 0.

Materials come from the ``ceng2mi_material`` BSDFs: a table maps each shape of the loaded scene
(its registry index) to its BSDF's row of material arrays, built from the shapes as Mitsuba
loaded them, never from the file's shapes (Mitsuba may merge shapes or identical BSDFs). Its
pieces: settings, primary_rays, surface, mistake_switches, mirror_loop, forced_inputs; the edge
decisions (watertight) and what they use below them.
"""

import drjit as dr
import mitsuba as mi

from . import geometry, retrace, watertight
from .formulas import LIGHTS_PER_WORD, NONE, light_matters
from .forced_inputs import ForcedInputs
from .kernel_cuts import kernel_inputs, kernel_outputs
from .mirror_loop import MirrorLoop
from .mistake_switches import MistakeSwitches
from .primary_rays import PrimaryRays
from .settings import _vec, check_mistakes, parse_light_table, shadow_words
from .surface import Surfaces
from .tables import registry_index

VARIANT = mi.variant()
MATERIAL_FIELDS = ("ambient", "diffuse", "specular", "mirror")


class _Tables:
    """Read-only per-render data (a plain object, that symbolic loops do not make their state)."""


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
        # The native tracer's edge decisions for primary, shadow and mirror rays
        # (watertight.refine): a geometry.Geometry, set by ceng2mi.render (or read from an exact
        # XML's geometry file); None: Embree's alone.
        self.watertight = None
        # refine decides only the rays near_edges cannot call surely decided; False: every ray
        # at a boundary (slower, the same image: the tests check it). ``edge_decisions``: which
        # rays it decides (the benchmark and tests measure what each kind costs and fixes).
        self.edge_prefilter = True
        self.edge_decisions = frozenset(("primary", "shadow", "mirror"))
        # How many rays of each kind the last render's refine decided on the host.
        self.edge_counts = {}
        # While refining (forced_inputs): whether the rays are refine's re-trace, and native's
        # answers it forces where ``use``: per light (use, blocked) shadows; per pixel and bounce
        # (use, origin, direction, to_miss) mirror rays and (use, point, normal) hits; in a
        # second pass per ray (shape, primitive, t, normal) the primary hit. None: the rays' own.
        self.retracing = self.force_shadows = self.force_reflection = self.force_hit = None
        self.force_surface = None
        # An exact XML's geometry file (geometry.write_file), read at the first render or by
        # load_geometry: ``watertight`` and, with ``precise``, ``precise_geometry``, as for a
        # .txt. Resolved now, while Mitsuba's file resolver knows the XML's folder.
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
        t.on = self._switches(t.jit)
        t.hit_id = None  # watertight.refine's record of a hit (set by render while refining)
        t.deep = None  # its record of bounces 2.. (pixel * (D - 1) + k - 2), or None
        t.deep_words = None  # and of their shadow words (one array per word), or None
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
        # Per shape (its registry index) its BSDF's row; row 0 is a black material for BSDFs
        # that are not ours (e.g. from foreign XML). (si.bsdf() would read the pointer from the
        # shapes' call data, at an offset that moves with their count: a kernel per scene.)
        row_of_bsdf = {registry_index(mi.BSDFPtr(m)): row
                       for row, m in enumerate(materials, start=1)}
        shapes = {registry_index(mi.ShapePtr(shape)): shape for shape in scene.shapes()}
        row_of = [0] * (max(shapes, default=0) + 1)
        for key, shape in shapes.items():
            row_of[key] = row_of_bsdf.get(registry_index(mi.BSDFPtr(shape.bsdf())), 0)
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
        if {"sphere-normal-unnormalized", "two-sided-lighting", "backface-culling"} & t.on.keys():
            self._shape_tables(scene, t)
        if t.precise:
            self._geometry_tables(scene, t)
        return t

    def _depth(self):
        """The bounce limit: MaxRecursionDepth, one more for mirror-depth-off-by-one."""
        return self.max_depth + ("mirror-depth-off-by-one" in self.mistakes)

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
        row = dr.gather(mi.UInt32, t.row_of, dr.reinterpret_array(mi.UInt32, si.shape), active)
        return (dr.gather(t.Color, t.ambient, row, active),
                dr.gather(t.Color, t.diffuse, row, active),
                dr.gather(t.Color, t.specular, row, active),
                dr.gather(t.Float, t.phong, row, active),
                dr.gather(t.Color, t.mirror, row, active))

    def _shade(self, scene, d, p, n, scale, mat, active, shadows=None, depth=0):
        """RULES.md's colour at a hit, without the mirror term. ``shadows``: a list that gets
        each light's shadow result (watertight.refine's shadow edges); ``depth``: the hit's
        bounce (0 the primary hit), where ``force_shadows`` says which answers are native's."""
        t = self.t
        ka, kd, ks, phong, _ = mat
        wo = -d
        colour = t.Color(0.0) if self.cast_only else ka * t.ambient_light
        pick = self._pick
        colour = pick("ambient-missing", t.Color(0.0), colour)
        ambient, blocked_any = colour, mi.Bool(False)  # (one-shadow-all-lights)
        colour = pick("ambient-per-light", colour * len(t.lights), colour)
        for k, (light_pos, intensity) in enumerate(t.lights):  # unrolled: one shadow ray per light
            to_light = light_pos - p
            dist2 = dr.squared_norm(to_light)
            dist = dr.sqrt(dist2)
            l = to_light / dist
            eps = self._offset(p, n, scale, l)
            origin, maxt = p + l * eps, dist - (eps - t.epsilon)
            origin = pick("shadow-offset-normal", p + n * self._offset(p, n, scale, n), origin)
            maxt = pick("shadow-offset-normal", dist, maxt)
            maxt = pick("shadow-beyond-light", t.Float(dr.inf), maxt)
            if "backface-culling" in self.mistakes:  # (STRUCTURAL: a Python branch)
                origin, maxt = self._cull(scene, origin, l, maxt, active)
            blocked = scene.ray_test(self._ray(origin, l, mi.Float(maxt)), active)
            if shadows is not None and self.force_shadows is not None:
                blocked = dr.if_stmt((blocked,), self.retracing, lambda b: self._forced_shadow(
                    self.force_shadows[k], b, active, depth), lambda b: b)
            lit = active & ~blocked
            blocked_any |= active & blocked
            if self.cast_only:
                colour = dr.select(lit, colour + 1.0, colour)
                continue
            l = pick("light-dir-unnormalized", to_light, l)
            h = pick("half-vector-unnormalized", l + wo, dr.normalize(l + wo))
            n_dot_l = dr.maximum(0.0, dr.dot(n, l))
            n_dot_h = dr.maximum(0.0, dr.dot(n, h))
            # (phong-reflection-vector: r = reflect(-l, n); (r.v) with v = wo)
            n_dot_h = pick("phong-reflection-vector",
                           dr.maximum(0.0, dr.dot(2.0 * dr.dot(n, l) * n - l, wo)), n_dot_h)
            # pow(x, phong) with C's pow(0, 0) = 1 and pow(0, p > 0) = 0; 0 below 2^-1022 too
            # (Dr.Jit 1.5's Float64 exp2 gives -inf on (-1024, -1023.5); native's subnormal
            # adds nothing to a level)
            power = dr.log2(n_dot_h) * phong
            spec = dr.select(phong == 0, 1.0,
                             dr.select((n_dot_h > 0) & (power > -1022.0), dr.exp2(power), 0.0))
            spec = pick("specular-gated", dr.select(n_dot_l > 0, spec, 0.0), spec)
            term = (intensity / pick("inverse-distance", dist, dist2)
                    * (kd * n_dot_l + ks * spec))
            term = pick("clamp-per-light", dr.minimum(term, 255.0), term)
            colour = dr.select(lit, colour + term, colour)
            if shadows is not None:  # blocked, and whether it matters (formulas.light_matters)
                matters = light_matters(dr.max(term), dist, dr.max(dr.abs(p)))
                shadows.extend((active & blocked, active & matters))
        return pick("one-shadow-all-lights", dr.select(blocked_any, ambient, colour), colour)

    def _reflect(self, d, p, n, scale):
        """The mirror ray: origin p + r*eps, direction r = d - 2 (d.n) n."""
        r = d - 2.0 * dr.dot(d, n) * n
        return self._pick("reflection-offset-normal", p + n * self._offset(p, n, scale, n),
                          p + r * self._offset(p, n, scale, r)), r

    def _bounce(self, scene, o, d, active, depth=1, record=None, shadows=None):
        """One ray's hit: (colour, km, next origin, next direction, hit). ``depth`` 0: a primary
        ray (a miss is the background), else a reflected one; a Python int outside the mirror
        loop, the loop's counter inside it. ``record``: a list that gets the hit (shape,
        primitive, valid); ``shadows``: _shade's."""
        t = self.t
        primary = depth == 0  # (a Python bool, or a mask in the loop)
        maxt = dr.inf
        if "backface-culling" in self.mistakes:  # (STRUCTURAL: a Python branch)
            o, maxt = self._cull(scene, o, d, t.Float(dr.inf), active)
        si = scene.ray_intersect(self._ray(o, d, mi.Float(maxt)), ray_flags=mi.RayFlags.Minimal,
                                 coherent=primary is True, active=active)
        if self.force_hit is not None:
            self._force_hit(si, active, depth)
        hit = active & si.is_valid()
        if record is not None:
            record.extend((si.shape, si.prim_index, hit))
        mat = self._material(si, hit)
        if primary is not True:
            ka = self._pick("ambient-missing-in-reflections", t.Color(0.0), mat[0])
            mat = (ka if primary is False else dr.select(primary, mat[0], ka),) + mat[1:]
        p, n, scale = self._surface(o, d, si, hit)
        p, n = self._native_surface(p, n, hit, depth)  # (where refine's re-trace forces it)
        local = self._shade(scene, d, p, n, scale, mat, hit, shadows, depth)
        miss = t.background if self.reflection_miss == "background" else t.Color(0.0)
        miss = self._pick("reflection-miss-black", t.Color(0.0), miss)
        miss = t.background if primary is True else \
            miss if primary is False else dr.select(primary, t.background, miss)
        contribution = dr.select(hit, local, dr.select(active, miss, 0.0))
        o, d = self._reflect(d, p, n, scale)
        return contribution, mat[4], t.Point(o), t.Vector(d), hit

    def _hit_id(self, shape, prim, valid):
        """What refine records of a hit (``t.hit_id``; NONE when nothing refines)."""
        return self.t.hit_id(shape, prim, valid) if self.t.hit_id else mi.UInt32(NONE)

    def trace(self, scene, o, d):
        """The colour seen along primary rays o + t*d (0..255 scale, unclamped). With mirrors,
        the primary ray is the mirror loop's first pass: one copy of the hit's code in the
        kernel (LLVM's time grows faster than a kernel's size)."""
        t = self.t
        mirrors = t.mirrors and self._depth() > 0
        if mirrors and "clamp-per-bounce" not in self.mistakes:
            colour, self.primary_hit, self.first_hit, self.shadow_words, \
                self.reflected_words = self._mirror_loop(scene, o, d)
            return colour
        # for watertight.refine, packed right away (few values stay live across the later
        # ray casts): the primary hit, and per light its shadow result and weight
        found, shadows = [], [] if t.hit_id else None
        colour, km, o, d, hit = self._bounce(scene, o, d, dr.full(mi.Bool, True, dr.width(d)),
                                             0, found, shadows)
        self.primary_hit = self._hit_id(*found)
        self.shadow_words, self.reflected_words = shadow_words(shadows or []), []
        if mirrors:  # (clamp-per-bounce: the bounces unrolled)
            return self._clamped_bounces(scene, o, d, colour, t.Color(km), hit & dr.any(km != 0))
        if "clamp-per-bounce" in self.mistakes:
            colour = dr.clip(colour, 0.0, 255.0)
        return colour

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
                    self.t.hit_id = watertight.tables(self, scene).hit_id
                    if self.t.mirrors and self._depth() > 1 and "mirror" in self.edge_decisions:
                        entries = width * height * (self._depth() - 1)
                        self.t.deep = dr.full(mi.UInt32, NONE, entries)
                        if self.lights and "shadow" in self.edge_decisions:
                            self.t.deep_words = [dr.zeros(mi.UInt32, entries) for _ in
                                                 range(-(-len(self.lights) // LIGHTS_PER_WORD))]
                o, d = self._primary_rays(sensor, width, height)
                if refining:  # the trace kernel's inputs: refine's re-trace runs it again
                    o, d = kernel_inputs(o, d)
                    self.retracing = self.retrace_flag(width * height, False)
                    self.force_shadows = self.forced_shadows(width * height)
                    self.force_surface = self.forced_surfaces(width * height)
                    if self.t.mirrors and self._depth() > 0 and "mirror" in self.edge_decisions:
                        self.force_reflection = self.forced_reflections(width * height)
                colour = self.trace(scene, o, d)
                # floor(c + 0.5) once truncated; the 8-bit cast of an int wraps modulo 256
                colour = self._pick("round-not-truncate", colour + 0.5, colour)
                colour = self._pick("no-clamp", colour - 256.0 * dr.floor(colour / 256.0), colour)
                flat = dr.ravel(mi.Color3f(colour))  # (in the trace kernel, not one after it)
                # Variant images (diagnose) keep Embree's edges: their rays are not the
                # native tracer's, and a mistake changes far more pixels than an edge does.
                if refining:
                    hits = retrace.packed_hits(self)
                    self.force_shadows = self.force_reflection = self.retracing = None
                    self.force_surface = None
                    kernel_outputs(flat, *hits.arrays())
                image = mi.TensorXf(flat, shape=(height, width, 3))
                if refining:
                    image = watertight.refine(self, scene, image, hits, width, height)
                if evaluate:
                    dr.eval(image)
                return image
            return self._render_scalar(scene, sensor, width, height)
        finally:
            del self.t
            self.first_hit = None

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


# The methods that live in their own modules (nanobind classes take a single base, so these are
# copied in rather than inherited as mixins).
for _part in (Surfaces, MistakeSwitches, PrimaryRays, MirrorLoop, ForcedInputs):
    for _name, _method in vars(_part).items():
        if callable(_method) and not _name.startswith("__"):
            setattr(HomeworkIntegrator, _name, _method)

mi.register_integrator("ceng2mi_whitted", lambda props: HomeworkIntegrator(props))
