"""Which rays watertight.refine must decide again: those that pass near enough to an edge for
float32 and the native tracer to disagree.

refine decides a ray on the host, exactly as native does, among the primitives the ray and
its image neighbours hit. That costs far more per ray than the render kernel, and of the
boundary rays (a pixel at an object's boundary or a seam, at a shadow's edge or a reflection's)
almost all pass far from any edge, where both engines agree. So ``select`` finds the boundary
rays from what the kernel recorded (``Hits``) and tests each, in Dr.Jit (Float64, all
threads), against the same candidates with native's own edge test and a margin: a ray whose
own hit is surely inside (and surely nearer, or surely within a shadow ray's reach) and whose
other candidates are surely missed or surely farther keeps the answer float32 gave; only the
rest go to refine. "Surely": every edge function beyond CLEAR_EDGE of native's rounding bounds
(refine itself looks near edges only within 1e6 of them), every t beyond CLEAR_T of the sizes
it is computed from.

The tests themselves and their margins live in tables (``Tables.test``), and edge_passes runs
them, once for every kind of ray; this module finds the boundary rays of the primary hit and
the first bounce and pairs each with its candidates (deep_edges: bounces 2..D).
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from . import index_sets
from .formulas import BLOCKED_BITS, LIGHTS_PER_WORD, NONE
from .host_tests import _border, boundary_pixels
from .native_chain import bounce_points, files_at, native_points, native_reflections


class Hits:
    """What the render kernel recorded per pixel for refine (Dr.Jit arrays, evaluated with the
    image; integrator.HomeworkIntegrator.trace): ``prims`` and ``reflected`` (Tables.hit_id of
    the primary hit and of the first mirror bounce's, NONE: no bounce cast; None: no mirror in
    the scene) and ``words`` (per 16 lights, one UInt32: bit k, light k's shadow ray blocked;
    bit 16 + k, its term adds half a level or more)."""

    def __init__(self, prims, reflected, words, lights, deep=None, reflected_words=(),
                 deep_words=()):
        self.prims, self.reflected, self.words, self.lights = prims, reflected, words, lights
        self.deep = deep  # bounces 2..D (deep_bounces.Bounces), None: none recorded
        self.reflected_words = list(reflected_words)  # bounce 1's hit, as ``words``
        self.deep_words = list(deep_words)  # bounces 2..D's hits, entries as ``deep``'s

    def deep_entry(self, pixels, bounce):
        """Where bounce ``bounce`` (2..D) of ``pixels`` is in ``deep`` and ``deep_words``
        (opaque, not literals: one compiled kernel for every depth and bounce)."""
        later = dr.width(self.deep) // dr.width(self.prims)
        return pixels * dr.opaque(mi.UInt32, later) + dr.opaque(mi.UInt32, bounce - 2)

    def arrays(self):
        return [self.prims] + self.words + self.reflected_words + self.deep_words \
            + [x for x in (self.reflected, self.deep) if x is not None]


def _bit(word, k):
    """Bit k of UInt32 words (Dr.Jit or numpy alike)."""
    return ((word >> k) & 1) != 0


class Bit:
    """Bit ``bit`` of per-pixel words (numpy), read only at the pixels asked for."""

    def __init__(self, words, bit):
        self.words, self.bit = words, bit

    def __getitem__(self, pixels):
        return _bit(self.words[pixels], self.bit)


# (column, row) steps to a pixel's candidates: itself, then its 4 (8) neighbours
AROUND4 = ((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))
AROUND8 = AROUND4 + ((1, 1), (1, -1), (-1, 1), (-1, -1))


def _step(pixels, di, dj, width, height):
    """The pixel (di, dj) away, clamped at the image's border."""
    row = pixels // width
    col = pixels - row * width
    c = dr.clip(mi.Int32(col) + di, 0, mi.Int32(width) - 1)
    r = dr.clip(mi.Int32(row) + dj, 0, mi.Int32(height) - 1)
    return mi.UInt32(r) * width + mi.UInt32(c)


def reader(values):
    """``values`` per image pixel (Dr.Jit) read at pixels: a function of the pixels. ``values``
    may be one already (deep_edges: a bounce's records, read where they lie)."""
    return values if callable(values) else (lambda px: dr.gather(type(values), values, px))


def _differs(values, pixels, width, height, around=AROUND4):
    """Per pixel of ``pixels``: whether ``values`` (per image pixel, Dr.Jit, or a reader)
    differ from a neighbour's (``around``)."""
    read = reader(values)
    own = read(pixels)
    found = mi.Bool(False)
    for di, dj in around[1:]:
        found |= read(_step(pixels, di, dj, width, height)) != own
    return found


def _pairs(pixels, around, width, height):
    """Every (pixel, candidate pixel) pair of ``pixels`` and the pixels ``around`` them:
    (index of the pixel in ``pixels``, index in ``around``, the pixel, the candidate pixel)."""
    pair = dr.arange(mi.UInt32, dr.width(pixels) * len(around))
    slot = pair // len(around)
    which = pair - slot * len(around)
    pixel = dr.gather(mi.UInt32, pixels, slot)
    di = dr.gather(mi.Int32, mi.Int32([a[0] for a in around]), which)
    dj = dr.gather(mi.Int32, mi.Int32([a[1] for a in around]), which)
    return slot, which, pixel, _step(pixel, di, dj, width, height)


NO_PIXELS = np.zeros(0, dtype=np.int64)


def select(tables, hits, width, height, nearest, shadow_rays):
    """The rays refine must decide (numpy flat pixel indices): ``primary``, ``shadows`` (one
    array per light), ``reflections`` and ``bounce shadows`` ({1: one array per light}, at
    the first mirror bounce's hit), the boundary pixels of each kind (as every_boundary finds
    them) that near_edges cannot call surely decided. They are looked for among the pixels
    whose primary hit, shadows or first reflected hit differ from a neighbour's, and on the
    image's border (a primary hit, or a mirror bounce). Bounces 2..D: deep_edges.select. The
    rays are tested by the passes ``nearest`` and ``shadow_rays`` (edge_passes), which fill
    the arrays in once run."""
    every = dr.arange(mi.UInt32, width * height)
    # the hits shaded, (bounce, shadow words per pixel): the primary hit's and bounce 1's
    shaded = [(0, hits.words)] + ([(1, hits.reflected_words)] if hits.reflected_words else [])
    # the image's size as kernel inputs, not literals: one compiled kernel for every resolution
    width, height = dr.opaque(mi.UInt32, width), dr.opaque(mi.UInt32, height)
    out = {"primary": NO_PIXELS, "shadows": [NO_PIXELS] * hits.lights, "reflections": NO_PIXELS,
           "bounce shadows": {1: [NO_PIXELS] * hits.lights} if hits.reflected_words else {}}
    # Another primitive than an 8-neighbour's counts where it is another object of the file, and
    # a seam alone (another triangle of the same mesh) only where the ray passes near an edge
    # of its own. On a dense mesh nearly every pixel is a seam: those are looked at apart, after.
    boundary, reflected, other_prim = _boundaries(
        [w for _, words in shaded for w in words], hits.reflected, hits.prims, every, width,
        height)
    if hits.reflected is not None:
        boundary |= (hits.reflected != NONE) & (_on_border(every, width, height) | reflected)
    # the image's border too: the triangle across an edge there may be hit by no pixel's ray
    border = _on_border(every, width, height) & (tables.file_index(hits.prims) != NONE)
    dr.eval(boundary, other_prim, border)  # (one kernel; the scatters below read them evaluated)
    apart = dr.compress(other_prim | border)
    own_edge = dr.zeros(mi.Bool, dr.width(every))  # (Tables.near_own_edge, where looked at)
    if dr.width(apart):
        ids = dr.gather(mi.UInt32, hits.prims, apart)
        other_object, _ = _others(tables, hits.prims, apart, ids, width, height, AROUND8)
        near_edge = tables.near_own_edge(*tables.primary_rays(apart), tables.file_index(ids))
        dr.scatter(own_edge, near_edge, apart)
        dr.scatter(boundary, True, apart, other_object | near_edge)
    near = dr.compress(boundary)
    if not dr.width(near):
        return out
    prims = dr.gather(mi.UInt32, hits.prims, near)
    files = tables.file_index(prims)
    lit = files != NONE
    # Every test of the pixels of ``near`` first, evaluated together: one kernel (each mask
    # evaluated where it is used was a kernel of its own, recomputing the neighbours' objects).
    # primary: another object than an 8-neighbour's; or another triangle, near an edge of its own
    other_object, other_prim = _others(tables, hits.prims, near, prims, width, height, AROUND8)
    seam = (other_prim & ~other_object | _on_border(near, width, height)) \
        & dr.gather(mi.Bool, own_edge, near)
    # per light: another shadow than an 8-neighbour's, where the light matters, at each hit
    # shaded (bounce 1's words are 0 where it has none)
    edges = [(bounce, j, _shadow_edges(w, near, width, height)
              & dr.select(lit, mi.UInt32(BLOCKED_BITS), 0))
             for bounce, words in shaded for j, w in enumerate(words)]  # (bounce, word, bits)
    # mirror pixels: the same for the first reflected hit, and the image's border
    mirrored = []
    if hits.reflected is not None:
        reflected = dr.gather(mi.UInt32, hits.reflected, near)
        mirror = lit & (reflected != NONE)
        other_r, other_prim_r = _others(tables, hits.reflected, near, reflected, width, height)
        mirrored = [reflected, mirror & other_prim_r & ~other_r,
                    mirror & (_on_border(near, width, height) | other_r)]
    dr.eval(files, other_object, seam, *(e[2] for e in edges), *mirrored)

    def among(mask):
        return dr.gather(mi.UInt32, near, dr.compress(mask))

    def narrowed(mask, test):
        """``mask`` (per pixel of ``near``) and ``test``, computed only where ``mask`` is set:
        test(pixels, their indices in near)."""
        at = dr.compress(mask)
        out = dr.zeros(mi.Bool, dr.width(near))
        if dr.width(at):
            dr.scatter(out, test(dr.gather(mi.UInt32, near, at), at), at)
        return out

    primary(tables, hits, among(other_object | seam), width, height, nearest, out)
    recorded = dict(shaded)
    for bounce, j, edge_bits in edges:
        into = out["bounce shadows"][1] if bounce else out["shadows"]
        leaves = (lambda px: bounce_points(tables, hits, px, 1)) if bounce else \
            (lambda px: native_points(tables, px, files_at(tables, hits.prims, px)))
        shadow_rays.add(recorded[bounce][j], _lights(hits, j), near, edge_bits, width, height,
                        leaves, into)
    if hits.reflected is None:
        return out
    reflected, seam_or_not, edge = mirrored
    seam = narrowed(seam_or_not, lambda px, at: tables.near_own_edge(
        *native_reflections(tables, px, dr.gather(mi.UInt32, files, at)),
        tables.file_index(dr.gather(mi.UInt32, reflected, at))))
    reflections(tables, hits, among(edge | seam), width, height, nearest, out)
    return out


# Half of a pixel's 8 (4) neighbours: the other half have it among theirs, so a difference
# between two pixels is found once, at the first of them, and read back at the other.
FORWARD8 = ((1, 0), (0, 1), (1, 1), (-1, 1))
FORWARD4 = FORWARD8[:2]
SHADOW, REFLECTED, PRIM = 0, 4, 6  # where each field's bits start in _boundaries' word


def _boundaries(shadow_words, reflected, prims, every, width, height):
    """Over the whole image (``every``): whether a pixel's shadows (``shadow_words``: the
    blocked bits) differ from an 8-neighbour's, and its ``reflected`` hit (None: none) and
    ``prims`` (8: a sliver between two triangles that diagonal neighbours' rays hit) and its
    ``reflected`` hit from a 4-neighbour's (three masks): _differs's answers, in two kernels
    that read each neighbour half as often."""
    fields = [(w, BLOCKED_BITS, FORWARD8, SHADOW) for w in shadow_words] \
        + [(prims, None, FORWARD8, PRIM)] \
        + ([(reflected, None, FORWARD4, REFLECTED)] if reflected is not None else [])
    row = every // width
    col = every - row * width
    found = mi.UInt32(0)
    for values, mask, forward, at in fields:
        for i, (di, dj) in enumerate(forward):
            there, index = _neighbour(every, row, col, di, dj, width, height)
            other = dr.gather(mi.UInt32, values, index, there)
            differs = other != values if mask is None else ((other ^ values) & mask) != 0
            found |= dr.select(there & differs, mi.UInt32(1 << (at + i)), 0)
    dr.eval(found)
    # and what the neighbours found that have this pixel as their forward[i]
    back = found
    for i, (di, dj) in enumerate(FORWARD8):
        mine = 1 << (SHADOW + i)
        mine |= 1 << (PRIM + i) | (1 << (REFLECTED + i) if i < len(FORWARD4) else 0)
        there, index = _neighbour(every, row, col, -di, -dj, width, height)
        # (not |=: that would change ``found`` itself, which the later gathers read)
        back = back | dr.gather(mi.UInt32, found, index, there) & mine
    return (back & (15 << SHADOW)) != 0, (back & (3 << REFLECTED)) != 0, \
        (back & (15 << PRIM)) != 0


def _neighbour(every, row, col, di, dj, width, height):
    """(whether the pixel (di, dj) away is in the image, its flat index) for each of ``every``
    (at ``row``, ``col``)."""
    there = mi.Bool(True)
    if dj:
        there = row < height - 1 if dj > 0 else row > 0
    if di:
        there &= col < width - 1 if di > 0 else col > 0
    index = every + di if di >= 0 else every - (-di)
    if dj:
        index = index + width if dj > 0 else index - width
    return there, index


def _shadow_edges(words, pixels, width, height):
    """Per pixel of ``pixels``: which lights' shadow (bits of the shadow ``words``, per image
    pixel, or their reader) differs from an 8-neighbour's where the light matters (bit i for
    the word's i-th)."""
    read = reader(words)
    own = read(pixels)
    changed = mi.UInt32(0)
    for di, dj in AROUND8[1:]:
        changed |= read(_step(pixels, di, dj, width, height)) ^ own
    return changed & (own >> LIGHTS_PER_WORD) & BLOCKED_BITS


def _lights(hits, word):
    """The lights of shadow word ``word`` (LIGHTS_PER_WORD a word)."""
    return list(range(LIGHTS_PER_WORD * word, min(LIGHTS_PER_WORD * (word + 1), hits.lights)))


def _others(tables, ids, pixels, own, width, height, around=AROUND4):
    """Per pixel of ``pixels`` (recorded hits ``own``): whether a neighbour's hit (``ids``,
    per image pixel; ``around``) is on another object of the file (or none where it has one,
    or the other way round), and whether it is another primitive."""
    own_object = tables.object(own)
    other_object, other_prim = mi.Bool(False), mi.Bool(False)
    for di, dj in around[1:]:
        nb = dr.gather(mi.UInt32, ids, _step(pixels, di, dj, width, height))
        other_object |= (tables.object(nb) != own_object) | ((nb == NONE) != (own == NONE))
        other_prim |= nb != own
    return other_object, other_prim


def _on_border(pixels, width, height):
    row = pixels // width
    col = pixels - row * width
    return (row == 0) | (row == height - 1) | (col == 0) | (col == width - 1)


def primary(tables, hits, pixels, width, height, nearest, out):
    """The primary rays of ``pixels`` (at an object's boundary or a seam), for ``nearest`` to
    put into out["primary"] those not surely decided as float32 decided them."""
    if not dr.width(pixels):
        return
    # (all 8 neighbours: where a triangle's edge runs along a row of rays, the pixel across
    # it whose ray hit that triangle may be a diagonal one)
    slot, _, _, near = _pairs(pixels, AROUND8[1:], width, height)
    o, d = tables.primary_rays(pixels)
    nearest.add(pixels, o, d, files_at(tables, hits.prims, pixels), slot,
                files_at(tables, hits.prims, near), out, "primary")


def reflections(tables, hits, pixels, width, height, nearest, out):
    """The first reflected rays (native's) of the mirror ``pixels`` (whose reflected hit is
    another object than a 4-neighbour's, a seam, or on the image's border), for ``nearest`` to
    put into out["reflections"] those not surely decided as float32 decided them."""
    if not dr.width(pixels):
        return
    slot, _, _, near = _pairs(pixels, AROUND4[1:], width, height)
    o, r = native_reflections(tables, pixels, files_at(tables, hits.prims, pixels))
    # a neighbour without a mirror hit has no say
    says = (dr.gather(mi.UInt32, hits.reflected, near) != NONE) \
        & (files_at(tables, hits.prims, near) != NONE)
    other = dr.select(says, files_at(tables, hits.reflected, near), NONE)
    nearest.add(pixels, o, r, files_at(tables, hits.reflected, pixels), slot, other, out,
                "reflections")


def every_boundary(host, width, height):
    """Every ray at a boundary (numpy flat pixel indices): ``primary`` (an object other than an
    8-neighbour's, or another triangle or the image's border, passing near an edge of its own:
    Tables.near_own_edge),
    ``shadows`` (per light: a shadow other than an 8-neighbour's, where the light matters)
    and ``reflections`` (the same for the first bounce's hit, or on the image's border);
    select keeps those it cannot call surely decided (without the pre-filter refine decides
    them all)."""
    lit = host.file_at(np.arange(width * height)) >= 0
    every = np.arange(width * height)
    edges = []
    for k, b in enumerate(host.blocked):
        edge = boundary_pixels(b[every].view(np.uint8), width, height, diagonal=True)
        edges.append(edge[host.matters(k, edge) & lit[edge]])
    border = _border(width, height)
    seams = index_sets.union(boundary_pixels(host.prims, width, height, diagonal=True),
                             border[lit[border]])
    primary = index_sets.union(boundary_pixels(host.object(host.prims), width, height,
                                               diagonal=True),
                               seams[_near_own_edge(host, seams)])
    mirror = np.zeros(0, dtype=np.int64)
    if host.reflected is not None:
        ids = np.where(host.mirror(every), host.object(host.reflected), NONE)
        mirror = index_sets.union(boundary_pixels(ids, width, height), border)
        seams = boundary_pixels(host.reflected, width, height)
        seams = seams[host.mirror(seams) & lit[seams]]
        mirror = index_sets.union(mirror, seams[_near_own_edge(host, seams, reflected=True)])
        mirror = mirror[host.mirror(mirror) & lit[mirror]]
    return {"primary": primary, "shadows": edges, "reflections": mirror}


def _near_own_edge(host, pixels, reflected=False):
    """Tables.near_own_edge of the primary rays of ``pixels`` (numpy), or of their first
    reflected rays."""
    if not len(pixels):
        return np.zeros(0, dtype=bool)
    tables, at = host.tables, mi.UInt32(pixels.astype(np.uint32))
    own = mi.UInt32(host.file_at(pixels).view(np.uint32))
    if reflected:
        rays = native_reflections(tables, at, own)
        own = mi.UInt32(host.reflected_file(pixels).view(np.uint32))
    else:
        rays = tables.primary_rays(at)
    return np.asarray(tables.near_own_edge(*rays, own), dtype=bool)
