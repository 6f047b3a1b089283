"""The primary rays and their mirror bounces: one symbolic loop for the render and for
watertight.refine's re-traced pixels, so that both run one compiled kernel, with one copy of a
hit's code. A piece of HomeworkIntegrator (copied into it)."""

import drjit as dr
import mitsuba as mi

from .formulas import LIGHTS_PER_WORD, NONE
from .settings import shadow_words


class MirrorLoop:
    def _mirror_loop(self, scene, o, d):
        """The primary rays o + t*d and their mirror bounces: (colour; what the primary ray and
        bounce 1 hit as ``t.hit_id`` records them, NONE where no ray was cast; the shadow words
        of the primary hit and of bounce 1's hit). When refining, bounces 2.. are recorded in
        ``t.deep`` and their shadow words in ``t.deep_words`` (entry pixel * (D - 1) + k - 2),
        bounce k's ray is native's where ``force_reflection`` (use, origin, direction,
        to_miss; entry pixel * D + k - 1) says so, and _shade reads bounce k's forced shadows
        at ``t.deep_slot``. Dr.Jit's symbolic loop written out (dr.while_loop, dr.if_stmt):
        @dr.syntax rewrote this function in every process, 10-20 ms of each ``ceng2mi
        render``."""
        t = self.t
        # the bounce limit D, opaque: the entries' strides are no literals (one kernel for
        # every depth)
        bounces = dr.opaque(mi.UInt32, self._depth())
        forced, width = self.force_reflection, dr.width(d)
        refining = forced is not None or t.deep is not None  # (never in the scalar variant)
        lane = dr.arange(mi.UInt32, width) if refining else None
        count = -(-len(t.lights) // LIGHTS_PER_WORD) if t.hit_id else 0
        miss = t.background if self.reflection_miss == "background" else t.Color(0.0)

        def forced_ray(o, d, colour, active, depth, throughput):
            """Bounce ``depth``'s ray native's where refine's re-trace forces it."""
            slot = lane * bounces + depth - 1
            use = dr.gather(mi.Bool, forced[0], slot, active & (depth > 0))
            o = dr.select(use, dr.gather(t.Point, forced[1], slot, use), o)
            d = dr.select(use, dr.gather(t.Vector, forced[2], slot, use), d)
            to_miss = use & dr.gather(mi.Bool, forced[3], slot, use)
            colour = dr.select(active & to_miss, colour + throughput * miss, colour)
            return o, d, colour, active & ~to_miss, depth, throughput

        def bounce(o, d, colour, throughput, active, depth, primary_hit, first_hit, words,
                   words1):
            if forced is not None:  # (symbolic: the render skips it, in the same kernel)
                o, d, colour, active, _, _ = dr.if_stmt(
                    (o, d, colour, active, depth, throughput), self.retracing, forced_ray,
                    lambda *state: state)
            if t.deep is not None:
                t.deep_slot = lane * (bounces - 1) + depth - 2
            found, shadows = [], [] if t.hit_id else None
            contribution, km, o, d, hit = self._bounce(scene, o, d, active, depth, found, shadows)
            hit_id = self._hit_id(*found)
            primary_hit = dr.select(depth == 0, hit_id, primary_hit)
            first_hit = dr.select(active & (depth == 1), hit_id, first_hit)
            if shadows is not None:
                now = shadow_words(shadows)
                words = [dr.select(depth == 0, now[k], words[k]) for k in range(count)]
                words1 = [dr.select(depth == 1, now[k], words1[k]) for k in range(count)]
                if t.deep_words is not None:  # (through t: a local would be loop state, and
                    for k in range(count):     # every scatter a copy of the whole array)
                        dr.scatter(t.deep_words[k], now[k], t.deep_slot, active & (depth >= 2))
            if t.deep is not None:
                dr.scatter(t.deep, hit_id, t.deep_slot, active & (depth >= 2))
            colour = colour + throughput * contribution
            throughput = throughput * km
            depth = depth + 1
            active = hit & dr.any(km != 0) & (depth <= t.max_depth)
            return o, d, colour, throughput, active, depth, primary_hit, first_hit, words, words1

        state = (o, d, t.Color(0.0), t.Color(1.0), dr.full(mi.Bool, True, width), mi.UInt32(0),
                 dr.full(mi.UInt32, NONE, width), dr.full(mi.UInt32, NONE, width),
                 [dr.zeros(mi.UInt32, width) for _ in range(count)],
                 [dr.zeros(mi.UInt32, width) for _ in range(count)])
        _, _, colour, _, _, _, primary_hit, first_hit, words, words1 = dr.while_loop(
            state, lambda *state: state[4], bounce, label="mirror loop")
        return colour, primary_hit, first_hit, words, words1
