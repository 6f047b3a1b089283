"""The integrator's mistake switches (ceng2mi.diagnose's catalogue, engine ``integrator``):
which are on (``_switches``, ``_pick``) and those that need more than a line in place: sphere
radii for the normal mistakes, backface culling, the per-bounce clamp. A mixin of
HomeworkIntegrator.

A render without mistakes has none of them in its kernel. With any mistake on, every switch is
in the kernel as an opaque flag, so all sets of mistakes share one compiled kernel per scene
structure (the diagnosis renders hundreds of sets; each set its own kernel was 0.3 s of LLVM a
set)."""

import drjit as dr
import mitsuba as mi

from .tables import registry_index

# backface-culling: how far past a back face a ray is cast again (relative to the distance
# travelled, plus an absolute floor in scene units), and at most how many back faces in a row.
CULL_STEP = 2.0 ** -20
CULL_PASSES = 64
# Switches that change the kernel's shape stay Python branches (a set holding one compiles a
# kernel of its own): the bounces unrolled, and the culling loop, which at every ray cast would
# double a render's tracing time.
STRUCTURAL = frozenset({"clamp-per-bounce", "backface-culling"})


class MistakeSwitches:
    def _switches(self, jit):
        """{id: True (on, a Python branch) or an opaque mi.Bool}; an id not in it is off. In a
        JIT variant with any mistake on, every integrator switch of the catalogue is there."""
        if not (jit and self.mistakes):
            return dict.fromkeys(self.mistakes, True)
        from ceng2mi.diagnose.catalogue import CATALOGUE

        on = {m: dr.opaque(mi.Bool, m in self.mistakes) for m, entry in CATALOGUE.items()
              if entry.engine == "integrator" and m not in STRUCTURAL}
        on.update(dict.fromkeys(self.mistakes & STRUCTURAL, True))
        return on

    def _on(self, name):
        """False, True or an opaque mi.Bool: whether the mistake ``name`` is on."""
        return self.t.on.get(name, False)

    def _pick(self, name, alt, value):
        """``alt`` where the mistake ``name`` is on, else ``value``."""
        on = self._on(name)
        if on is True or on is False:
            return alt if on else value
        return dr.select(on, alt, value)

    def _shape_tables(self, scene, t):
        """For the normal and culling mistakes: each shape's sphere radius by registry index
        (0: a mesh)."""
        radius = {}
        for shape in scene.shapes():
            reg = registry_index(mi.ShapePtr(shape))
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
        if (on := self._on("sphere-normal-unnormalized")) is not False:
            radius = self._hit_radius(si, hit)
            n = dr.select(on & (radius > 0), n * radius, n)
        if (on := self._on("two-sided-lighting")) is not False:
            n = dr.select(on & (self._hit_radius(si, hit) == 0) & (dr.dot(n, d) > 0), -n, n)
        return n

    def _cull(self, scene, o, d, maxt, active):
        """backface-culling: (origin, maxt) moved past the triangles a ray o + t*d (t < maxt)
        meets from behind before its first front hit, so that a cast from there finds it. (A
        dr.while_loop: @dr.syntax would rewrite it in every process.)"""
        def past_one(o, maxt, back, passes):
            si = scene.ray_intersect(self._ray(o, d, mi.Float(maxt)),
                                     ray_flags=mi.RayFlags.Minimal, coherent=False, active=back)
            back = si.is_valid() & (self._hit_radius(si, back) == 0) & (dr.dot(si.n, d) > 0)
            step = self.t.Float(si.t) * (1.0 + CULL_STEP) + CULL_STEP
            o = dr.select(back, o + d * step, o)
            maxt = dr.select(back, maxt - step, maxt)
            return o, maxt, back & (passes + 1 < CULL_PASSES), passes + 1

        o, maxt, _, _ = dr.while_loop((o, maxt, mi.Bool(active), mi.UInt32(0)),
                                      lambda o, maxt, back, passes: back, past_one,
                                      label="backface culling")
        return o, maxt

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

