"""What watertight.refine's re-trace forces on the trace kernel: native's shadow answers,
native's mirror rays, native's hit points and native's primary hit, per ray, as kernel inputs.
The render passes the same inputs with nothing used, so that both run one compiled kernel. A
piece of HomeworkIntegrator (copied into it).
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from .kernel_cuts import aligned, kernel_inputs


class ForcedInputs:
    def retrace_flag(self, count, on):
        """``retracing`` for ``count`` rays: whether they are refine's re-trace, an opaque Bool
        per ray (a kernel input, not a literal: one kernel for the render and the re-trace).
        The forced reads are a symbolic branch on it, which the render skips: they were half
        of the demo's render kernel (82 ms against 54 for Embree alone; now 49 against 51)."""
        return self._nothing(count, "retracing") if not on else dr.opaque(mi.Bool, True, count)

    def _forced_shadow(self, force, blocked, active, depth):
        """A light's shadow answer where refine forces native's (``force``: (use, answer) at the
        primary hit, bounce 1 and bounces 2..D, forced_shadows), else ``blocked``."""
        blocked = dr.select(force[0] & (depth == 0), force[1], blocked)
        if len(force) > 2:
            blocked = dr.select(force[2] & (depth == 1), force[3], blocked)
        if len(force) > 4:  # (per pixel and bounce: mirror_loop's t.deep_slot)
            slot = self.t.deep_slot
            use = dr.gather(mi.Bool, force[4], slot, active & (depth >= 2))
            blocked = dr.select(use, dr.gather(mi.Bool, force[5], slot, use), blocked)
        return blocked

    def forced_shadows(self, count, answers=None, reflected=None, deep=None):
        """``force_shadows`` for ``count`` rays: native's ``answers`` at the primary hit ((lights,
        count) bools) or none used, and through the mirror loop at bounce 1's hit (``reflected``:
        (use, answers)) and at bounces 2.. (``deep``: (use (count, D - 1), answers (lights,
        count, D - 1))) where the kernel records them, as the trace kernel's inputs either way."""
        use = None if answers is None else np.ones(count, dtype=bool)
        looped = self.t.mirrors and self._depth() > 0
        use1, answers1 = reflected if reflected is not None else (None, None)
        recorded = self.t.deep_words is not None
        entries = count * (self._depth() - 1)
        deep = deep if deep is not None else (None, None)

        def of(answers, k):
            return None if answers is None else answers[k]

        def bools(values, count, slot):
            return self._nothing(count, (slot, k)) if values is None else _bools(values)

        out = []
        for k in range(len(self.lights)):
            arrays = [bools(use, count, 0), bools(of(answers, k), count, 1)]
            if looped:
                arrays += [bools(use1, count, 2), bools(of(answers1, k), count, 3)]
            arrays = kernel_inputs(*arrays)
            if recorded:  # (per pixel and bounce: inputs of another width)
                arrays += kernel_inputs(bools(deep[0], entries, 4),
                                        bools(of(deep[1], k), entries, 5))
            out.append(arrays)
        return out

    def forced_reflections(self, count, answers=None):
        """``force_reflection`` for ``count`` rays: refine's (use, origin, direction, to_miss)
        per ray and bounce (retrace's, from native's chain) or none used, as the loop's inputs
        either way."""
        if answers is None:  # (the origins and directions: never read, any table of 2 or more)
            answers = (None, np.zeros(6), np.zeros(6), np.zeros(2, dtype=bool))
        use, fo, fd, to_miss = (None if a is None else aligned(np.ravel(a)) for a in answers)
        use = self._nothing(count * self._depth(), "reflection") if use is None else _bools(use)
        return use, self.t.Float(fo), self.t.Float(fd), mi.Bool(to_miss)

    def forced_surfaces(self, count, surfaces=None):
        """``force_surface`` for ``count`` rays: native's (use, point, normal) per ray and bounce
        0..D (numpy; retrace's, in the scene's coordinates) or none used, as the trace kernel's
        inputs either way."""
        if surfaces is None:  # (the points and normals: never read, any table of 2 or more)
            entries = count * (self._depth() + 1)
            return self._nothing(entries, "surface"), self.t.Float(np.zeros(6)), \
                self.t.Float(np.zeros(6))
        use, points, normals = surfaces
        return (_bools(use), self.t.Float(aligned(np.ravel(points))),
                self.t.Float(aligned(np.ravel(normals))))

    def _native_surface(self, p, n, hit, depth):
        """(p, n) of a hit, or native's hit point and normal where the re-trace forces them
        (``force_surface``): its ray starts moved into the chosen primitive, so that float32
        meets it, and that ray's own hit lies as far off native's (1e-5 of the distance: a
        phong exponent of 1000 sees it)."""
        if self.force_surface is None:
            return p, n
        use, points, normals = self.force_surface
        t = self.t

        def forced(p, n):
            entries = dr.opaque(mi.UInt32, self._depth() + 1)
            slot = dr.arange(mi.UInt32, dr.width(hit)) * entries + depth
            on = dr.gather(mi.Bool, use, slot, hit)
            return (dr.select(on, dr.gather(t.Point, points, slot, on), p),
                    dr.select(on, dr.gather(t.Vector, normals, slot, on), n))

        # (symbolic: the render skips it, in the same kernel)
        return dr.if_stmt((p, n), self.retracing, forced, lambda p, n: (p, n))

    def _force_hit(self, si, active, depth):
        """Native's hit (``force_hit``: the scene's shapes; per ray and bounce 0..D whether,
        shape, primitive, t, normal) in place of float32's where forced. Only the re-trace's
        second pass has it, in a kernel of its own: in the render's kernel, even as a branch
        the render skipped, it cost the demo's main kernel 37 % (109 -> 149 ms at 800x800,
        alternating)."""
        shapes, use, shape, prim, t_hit, n = self.force_hit
        entries = dr.opaque(mi.UInt32, self._depth() + 1)
        slot = dr.arange(mi.UInt32, dr.width(si.t)) * entries + depth
        on = dr.gather(mi.Bool, use, slot, active)
        si.t = dr.select(on, dr.gather(mi.Float, t_hit, slot, on), si.t)
        si.shape = dr.select(on, dr.gather(mi.ShapePtr, shapes,
                                           dr.gather(mi.UInt32, shape, slot, on), on), si.shape)
        si.prim_index = dr.select(on, dr.gather(mi.UInt32, prim, slot, on), si.prim_index)
        si.n = dr.select(on, dr.gather(mi.Vector3f, n, slot, on), si.n)

    def forced_hits(self, scene, hits):
        """``force_hit`` from native's ``hits`` per ray and bounce 0..D (whether, shape: its
        index in scene.shapes(), primitive, t along the ray cast, normal; numpy)."""
        use, shape, prim, t_hit, n = hits
        return (scene.shapes_dr(), _bools(use), mi.UInt32(aligned(np.ravel(shape), np.uint32)),
                mi.UInt32(aligned(np.ravel(prim), np.uint32)),
                mi.Float(aligned(np.ravel(t_hit), np.float32)),
                mi.Float(aligned(np.ravel(n), np.float32)))

    def _nothing(self, count, slot):
        """An input of ``count`` False for ``slot``, made once and kept: never written, and made
        afresh each render they were 1.3 ms of memsets (the demo at 800x800). One array per
        slot: an input read twice is another kernel."""
        if "_nothing_forced" not in self.__dict__:
            self._nothing_forced = _Kept()
        kept = self._nothing_forced.arrays
        if len(kept) > 64:  # (a few images' sizes: the render's and some re-traces')
            kept.clear()
        if (count, slot) not in kept:
            kept[count, slot] = dr.opaque(mi.Bool, False, count)
        return kept[count, slot]


class _Kept:
    """Arrays kept across renders, out of Dr.Jit's sight: the symbolic loop captures the
    integrator's attributes, and would make the dict's arrays its state."""

    def __init__(self):
        self.arrays = {}


def _bools(values):
    """A Bool kernel input from numpy ``values``."""
    return mi.Bool(aligned(np.ravel(values), bool))
