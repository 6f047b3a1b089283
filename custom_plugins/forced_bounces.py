"""The mirror bounces of watertight.refine's re-traced pixels, with native's ray forced at each
bounce where deep_bounces.forced says so. A piece of HomeworkIntegrator (copied into it)."""

import drjit as dr
import mitsuba as mi


class ForcedBounces:
    @dr.syntax
    def _forced_bounces(self, scene, o, d, colour, throughput, active):
        """The mirror bounces of watertight.refine's re-traced pixels: bounce k's ray is
        native's where ``force_reflection`` (use, origin, direction, to_miss; flat, entry
        pixel * D + k - 1) says so."""
        use_all, fo_all, fd_all, miss_all = self.force_reflection
        t, bounces = self.t, self._depth()
        miss = t.background if self.reflection_miss == "background" else t.Color(0.0)
        lane, depth = dr.arange(mi.UInt32, dr.width(active)), mi.UInt32(1)
        while active:
            slot = lane * bounces + depth - 1
            use = dr.gather(mi.Bool, use_all, slot, active)
            o = dr.select(use, dr.gather(t.Point, fo_all, slot, use), o)
            d = dr.select(use, dr.gather(t.Vector, fd_all, slot, use), d)
            to_miss = use & dr.gather(mi.Bool, miss_all, slot, use)
            colour = dr.select(active & to_miss, colour + throughput * miss, colour)
            active &= ~to_miss
            contribution, km, o, d, hit = self._bounce(scene, o, d, active)
            colour += throughput * contribution
            throughput *= km
            depth += 1
            active = hit & dr.any(km != 0) & (depth <= t.max_depth)
        return colour
