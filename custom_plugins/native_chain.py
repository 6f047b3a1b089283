"""Native's rays at image pixels, in Dr.Jit (Float64), along what the render kernel recorded
(near_edges.Hits): the primary hit, the first reflected ray, and the chain of reflected rays
to any bounce. near_edges tests these rays; the host decisions build the same in numpy
(deep_bounces.Bounces.chain).
"""

import drjit as dr
import mitsuba as mi

from .formulas import NONE


def native_points(tables, pixels, own):
    """Native's primary ray direction, hit point, normal and size (Tables.surface) at
    ``pixels``, whose primary hit is file index ``own``."""
    o, d = tables.primary_rays(pixels)
    _, p, n, scale = tables.surface(o, d, own, own != NONE)
    return d, p, n, scale


def native_reflections(tables, pixels, own):
    """Native's first reflected ray (origin, direction) at ``pixels`` (primary hit ``own``):
    r = d - 2 (d.n) n, origin p + r*eps."""
    d, p, n, _ = native_points(tables, pixels, own)
    r = d - n * (2 * dr.dot(d, n))
    return p + r * tables.epsilon, r


def bounce_points(tables, hits, pixels, bounce):
    """Native's ray direction of mirror bounce ``bounce`` (1: the first) along the recorded
    chain, and the hit point, normal and size on that bounce's recorded hit (Tables.surface),
    at ``pixels``."""
    o, r = native_reflections(tables, pixels, files_at(tables, hits.prims, pixels))
    own = files_at(tables, hits.reflected, pixels)
    _, p, n, scale = tables.surface(o, r, own, own != NONE)
    for k in range(2, bounce + 1):
        _, (r, p, n, scale) = next_bounce(tables, hits, pixels, k, r, p, n)
    return r, p, n, scale


def next_bounce(tables, hits, pixels, bounce, r, p, n):
    """Native's ray of bounce ``bounce`` (2..D) from the hit before it (the ray's direction
    ``r``, native's point ``p`` and normal ``n`` there), r - 2 (r.n) n from p + r*eps, and the
    same as bounce_points on its recorded hit: ((origin, direction), (direction, point, normal,
    size))."""
    dr.eval(r, p, n)  # (each step from evaluated rays: one compiled kernel for every bounce)
    r = r - n * (2 * dr.dot(r, n))
    origin = p + r * tables.epsilon
    own = files_at(tables, hits.deep, hits.deep_entry(pixels, bounce))
    _, p, n, scale = tables.surface(origin, r, own, own != NONE)
    return (origin, r), (r, p, n, scale)


def looked_up(pixels, values, count):
    """near_edges.shadows' leaves from ``values`` computed per pixel of ``pixels``: at any of
    those pixels (of an image of ``count``), evaluated (so that the kernels after it are the
    other passes')."""
    slot = dr.zeros(mi.UInt32, count)
    dr.scatter(slot, dr.arange(mi.UInt32, dr.width(pixels)), pixels)

    def leaves(px):
        at = dr.gather(mi.UInt32, slot, px)
        out = [dr.gather(type(v), v, at) for v in values]
        dr.eval(*out)
        return out

    return leaves


def files_at(tables, ids, pixels):
    """File indices of the recorded hits ``ids`` (per image pixel) at ``pixels``."""
    return tables.file_index(dr.gather(mi.UInt32, ids, pixels))
