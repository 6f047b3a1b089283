"""``ceng2mi_whitted``: RULES.md as a Mitsuba integrator (Blinn-Phong, hard shadows, mirrors).

Parameters: ``max_depth`` (mirror bounces), ``shadow_epsilon``, ``ambient`` and ``background``
(3-vectors, 0..255 scale), ``reflection_miss`` (``background`` or ``black``: what a reflected ray
that hits nothing contributes) and ``lights``: the point lights as a table, one light per
``;``-separated row of six numbers ``x y z r g b`` (position, intensity).

It overrides ``render()``: one ray per pixel through the pixel centre, built in double precision
from the ``ceng2mi_camera`` sensor (any other sensor is sampled at pixel centres). The kernel is
specialised to the scene: the light loop is unrolled in Python, there are no shadow rays without
lights and no mirror loop when no material mirrors or the depth is 0; the mirror recursion is one
symbolic ``@dr.syntax`` loop. Scene constants enter the kernel as opaque values, so scenes with
the same structure share one compiled kernel (Dr.Jit's kernel cache, ``DRJIT_CACHE_DIR``).

Materials come from the ``ceng2mi_material`` BSDFs: a table maps each BSDF's registry index to a
row of material arrays, so a hit finds its material through the BSDF pointer, never through shape
identity (Mitsuba may merge shapes or identical BSDFs).
"""

import drjit as dr
import mitsuba as mi

VARIANT = mi.variant()
MATERIAL_FIELDS = ("ambient", "diffuse", "specular", "mirror")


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
        # Benchmarks only (ceng2mi.render_bench): cast the same rays, skip the shading maths.
        self.cast_only = False

    # -- set-up -------------------------------------------------------------------------------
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
        if not t.jit:
            # Scalar: the BSDF object itself is at hand on every hit.
            t.by_id = {m.material_id: m for m in materials}
            return t
        # Row 0 is a black material for shapes that are not ours (e.g. from foreign XML).
        reg = [dr.reinterpret_array(mi.UInt32, mi.BSDFPtr(m))[0] for m in materials]
        row_of = [0] * (max(reg, default=0) + 1)
        for row, r in enumerate(reg, start=1):
            row_of[r] = row
        t.row_of = mi.UInt32(row_of)
        rows = [None] + materials
        for name in MATERIAL_FIELDS:
            flat = [0.0, 0.0, 0.0]
            for m in materials:
                flat.extend(getattr(m, name))
            setattr(t, name, mi.Float(flat))
        t.phong = mi.Float([0.0] + [m.phong for m in materials])
        del rows
        # Scene constants as opaque values: they do not end up in the kernel's source.
        t.ambient_light = dr.opaque(mi.Color3f, self.ambient)
        t.background = dr.opaque(mi.Color3f, self.background)
        t.epsilon = dr.opaque(mi.Float, self.shadow_epsilon)
        t.lights = [(dr.opaque(mi.Point3f, pos), dr.opaque(mi.Color3f, inten))
                    for pos, inten in self.lights]
        t.max_depth = dr.opaque(mi.UInt32, self.max_depth)
        return t

    def _scalar_constants(self, t):
        t.ambient_light = mi.Color3f(self.ambient)
        t.background = mi.Color3f(self.background)
        t.epsilon = mi.Float(self.shadow_epsilon)
        t.lights = [(mi.Point3f(pos), mi.Color3f(inten)) for pos, inten in self.lights]
        t.max_depth = self.max_depth

    # -- per hit ------------------------------------------------------------------------------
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
        return (dr.gather(mi.Color3f, t.ambient, row, active),
                dr.gather(mi.Color3f, t.diffuse, row, active),
                dr.gather(mi.Color3f, t.specular, row, active),
                dr.gather(mi.Float, t.phong, row, active),
                dr.gather(mi.Color3f, t.mirror, row, active))

    def _shade(self, scene, ray, si, mat, active):
        """RULES.md's colour at a hit, without the mirror term. Returns (colour, p, n)."""
        t = self.t
        ka, kd, ks, phong, _ = mat
        # The hit point as the native tracer computes it: p = o + t*d.
        p = ray.o + si.t * ray.d
        n = si.n
        wo = -ray.d
        colour = mi.Color3f(0.0) if self.cast_only else ka * t.ambient_light
        for light_pos, intensity in t.lights:  # unrolled: one shadow ray per light
            to_light = light_pos - p
            dist2 = dr.squared_norm(to_light)
            dist = dr.sqrt(dist2)
            l = to_light / dist
            shadow = mi.Ray3f(p + l * t.epsilon, l, dist, 0.0, mi.Color0f())
            lit = active & ~scene.ray_test(shadow, active)
            if self.cast_only:
                colour = dr.select(lit, colour + 1.0, colour)
                continue
            h = dr.normalize(l + wo)
            n_dot_l = dr.maximum(0.0, dr.dot(n, l))
            n_dot_h = dr.maximum(0.0, dr.dot(n, h))
            # pow(x, phong) with C's pow(0, 0) = 1 and pow(0, p > 0) = 0.
            spec = dr.select(phong == 0, 1.0,
                             dr.select(n_dot_h > 0, dr.exp2(dr.log2(n_dot_h) * phong), 0.0))
            term = intensity / dist2 * (kd * n_dot_l + ks * spec)
            colour = dr.select(lit, colour + term, colour)
        return colour, p, n

    def _reflect(self, ray, p, n):
        d = ray.d
        r = d - 2.0 * dr.dot(d, n) * n
        return mi.Ray3f(p + r * self.t.epsilon, r, dr.inf, 0.0, mi.Color0f())

    def _bounce(self, scene, ray, active):
        """One reflected ray: (contribution, km, next ray, hit)."""
        si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.Minimal, coherent=False,
                                 active=active)
        hit = active & si.is_valid()
        mat = self._material(si, hit)
        local, p, n = self._shade(scene, ray, si, mat, hit)
        miss = self.t.background if self.reflection_miss == "background" else mi.Color3f(0.0)
        contribution = dr.select(hit, local, dr.select(active, miss, 0.0))
        return contribution, mat[4], self._reflect(ray, p, n), hit

    @dr.syntax
    def _mirror_loop(self, scene, ray, colour, throughput, active):
        depth = mi.UInt32(1)
        while active:
            contribution, km, ray, hit = self._bounce(scene, ray, active)
            colour += throughput * contribution
            throughput *= km
            depth += 1
            active = hit & dr.any(km != 0) & (depth <= self.t.max_depth)
        return colour

    def trace(self, scene, ray):
        """The colour seen along primary rays (0..255 scale, unclamped)."""
        t = self.t
        si = scene.ray_intersect(ray, ray_flags=mi.RayFlags.Minimal, coherent=True)
        hit = si.is_valid()
        mat = self._material(si, hit)
        local, p, n = self._shade(scene, ray, si, mat, hit)
        colour = dr.select(hit, local, t.background)
        if t.mirrors and self.max_depth > 0:
            km = mat[4]
            active = hit & dr.any(km != 0)
            colour = self._mirror_loop(scene, self._reflect(ray, p, n), colour, mi.Color3f(km),
                                       active)
        return colour

    # -- rays ---------------------------------------------------------------------------------
    def _primary_rays(self, sensor, width, height):
        """Pixel-centre rays for all pixels, row 0 at the top, in double precision."""
        idx = dr.arange(mi.UInt32, width * height)
        # opaque: one compiled kernel serves every resolution
        row = idx // dr.opaque(mi.UInt32, width)
        col = idx - row * dr.opaque(mi.UInt32, width)
        if not hasattr(sensor, "pixel_geometry"):
            pos = mi.Point2f((mi.Float(col) + 0.5) / width, (mi.Float(row) + 0.5) / height)
            ray, _ = sensor.sample_ray(0.0, 0.5, pos, mi.Point2f(0.5))
            return mi.Ray3f(ray.o, ray.d, dr.inf, 0.0, mi.Color0f())
        e, q, du, dv = sensor.pixel_geometry()
        fi = mi.Float64(col) + 0.5
        fj = mi.Float64(row) + 0.5
        e64 = dr.opaque(mi.Point3d, e)
        s = dr.opaque(mi.Point3d, q) + fi * dr.opaque(mi.Vector3d, du) \
            - fj * dr.opaque(mi.Vector3d, dv)
        d = dr.normalize(s - e64)
        return mi.Ray3f(mi.Point3f(e64), mi.Vector3f(d), dr.inf, 0.0, mi.Color0f())

    def render(self, scene, sensor=0, seed=0, spp=0, develop=True, evaluate=True):
        if isinstance(sensor, int):
            sensor = scene.sensors()[sensor]
        width, height = (int(c) for c in sensor.film().size())
        self.t = self._tables(scene)
        try:
            if self.t.jit:
                colour = self.trace(scene, self._primary_rays(sensor, width, height))
                image = mi.TensorXf(dr.ravel(colour), shape=(height, width, 3))
                if evaluate:
                    dr.eval(image)
                return image
            return self._render_scalar(scene, sensor, width, height)
        finally:
            del self.t

    def _render_scalar(self, scene, sensor, width, height):
        import numpy as np

        self._scalar_constants(self.t)
        out = np.zeros((height, width, 3), dtype=np.float32)
        geometry = sensor.pixel_geometry() if hasattr(sensor, "pixel_geometry") else None
        for j in range(height):
            for i in range(width):
                if geometry:
                    e, q, du, dv = geometry
                    s = [q[k] + (i + 0.5) * du[k] - (j + 0.5) * dv[k] for k in range(3)]
                    d = [s[k] - e[k] for k in range(3)]
                    norm = sum(c * c for c in d) ** 0.5
                    ray = mi.Ray3f(mi.Point3f(e), mi.Vector3f([c / norm for c in d]), dr.inf,
                                   0.0, mi.Color0f())
                else:
                    ray, _ = sensor.sample_ray(0.0, 0.5, mi.Point2f((i + 0.5) / width,
                                                                    (j + 0.5) / height),
                                               mi.Point2f(0.5))
                out[j, i] = self.trace(scene, ray)
        return mi.TensorXf(out)

    def sample(self, scene, sampler, ray, medium=None, active=True):
        # For callers that drive the integrator through Mitsuba's own film path.
        self.t = self._tables(scene)
        if not self.t.jit:
            self._scalar_constants(self.t)
        try:
            colour = self.trace(scene, mi.Ray3f(ray.o, ray.d, dr.inf, 0.0, mi.Color0f()))
        finally:
            del self.t
        return colour, mi.Bool(True), []

    def traverse(self, callback):
        pass

    def to_string(self):
        return (f"HomeworkIntegrator[max_depth={self.max_depth}, "
                f"shadow_epsilon={self.shadow_epsilon}, lights={len(self.lights)}, "
                f"reflection_miss={self.reflection_miss}]")


mi.register_integrator("ceng2mi_whitted", lambda props: HomeworkIntegrator(props))
