"""Which rays of mirror bounces 2..D refine must decide again: near_edges.select's test, at
each later bounce's hits.

Only the pixels with a hit at bounce k are looked at (few: a mirror seen in a mirror), and
native's chain of rays to them is stepped once a bounce (native_chain.next_bounce). At each
bounce k two kinds of ray are picked: native's k-th reflected ray, where the k-th hits differ
from a 4-neighbour's, to be tested against the pixel's and its neighbours' k-th hits; and the
shadow rays from the k-th hit, at the edges of each light's shadow there. The passes of
edge_passes test them with near_edges' rays.
"""

import drjit as dr
import mitsuba as mi

from .formulas import NONE
from .native_chain import bounce_points, looked_up, next_bounce
from .near_edges import AROUND4, NO_PIXELS, _differs, _lights, _pairs, _shadow_edges


def select(tables, hits, width, height, nearest, shadow_rays):
    """({bounce: the pixels whose reflected ray there is not surely decided as float32 decided
    it}, {bounce: per light the pixels at the edge of its shadow at that bounce's hit whose
    shadow ray is not surely decided}) for bounces 2..D (numpy flat pixel indices), filled in
    once the passes ``nearest`` and ``shadow_rays`` (edge_passes) run."""
    if hits.deep is None:
        return {}, {}
    every = dr.arange(mi.UInt32, width * height)
    later = dr.width(hits.deep) // dr.width(every)  # (D - 1 entries per pixel)
    # the image's size as kernel inputs, not literals: one compiled kernel for every resolution
    width, height = dr.opaque(mi.UInt32, width), dr.opaque(mi.UInt32, height)
    rays = {k: NO_PIXELS for k in range(2, later + 2)}
    lit = {k: [NO_PIXELS] * hits.lights for k in rays} if hits.deep_words else {}
    pixels, chain = every, None
    for k in rays:
        # bounce k's records read where they lie (copied out per image pixel they were 2 of
        # the 3 full-image kernels a bounce)
        ids = _at_bounce(hits, hits.deep, k)
        keep = dr.compress(ids(pixels) != NONE)
        pixels = dr.gather(mi.UInt32, pixels, keep)
        if not dr.width(pixels):  # (no k-th hit: none further)
            break
        before = bounce_points(tables, hits, pixels, 1) if chain is None else \
            [dr.gather(type(v), v, keep) for v in chain]
        ray, chain = next_bounce(tables, hits, pixels, k, *before[:3])
        _reflections(tables, ids, pixels, ray, width, height, nearest, rays, k)
        if not hits.deep_words:
            continue
        # (its shadow rays are cast from these pixels alone: a pair is kept only where the
        # other one is blocked)
        words = [_at_bounce(hits, w, k) for w in hits.deep_words]
        leaves = looked_up(pixels, chain, dr.width(every))
        for j, w in enumerate(words):
            shadow_rays.add(w, _lights(hits, j), pixels, _shadow_edges(w, pixels, width, height),
                            width, height, leaves, lit[k])
    return rays, lit


def _reflections(tables, ids, pixels, ray, width, height, nearest, into, key):
    """The k-th rays (native's ``ray``: origin, direction, per pixel of ``pixels``) of the
    ``pixels`` whose k-th hit (``ids``, its reader) differs from a 4-neighbour's, for
    ``nearest`` to put into into[key] those not surely decided as float32 decided them, among
    the pixel's and its neighbours' k-th hits (a neighbour without a k-th ray has no say)."""
    at = dr.compress(_differs(ids, pixels, width, height))
    if not dr.width(at):
        return
    pixels = dr.gather(mi.UInt32, pixels, at)
    slot, _, _, near = _pairs(pixels, AROUND4[1:], width, height)
    o, r = (dr.gather(type(v), v, at) for v in ray)
    other = ids(near)
    other = dr.select(other != NONE, tables.file_index(other), NONE)
    nearest.add(pixels, o, r, tables.file_index(ids(pixels)), slot, other, into, key)


def _at_bounce(hits, records, bounce):
    """A reader (near_edges.reader) of ``records`` (``Hits.deep`` or one of its shadow words)
    at mirror bounce ``bounce`` (2..D)."""
    return lambda pixels: dr.gather(mi.UInt32, records, hits.deep_entry(pixels, bounce))
