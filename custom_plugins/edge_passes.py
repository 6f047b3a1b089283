"""One pass for each kind of ray that near_edges and deep_edges pick at the boundaries: the rays
of every bounce are gathered first (``add``), then tested together (``run``), so that a render
launches one set of test kernels whatever its mirror depth and number of lights, instead of a
set per bounce and shadow word.

- ``NearestRays``: rays whose nearest hit float32 found (the primary rays, every mirror
  bounce's reflected rays), tested against their candidates with Tables.nearest_unsure;
- ``ShadowRays``: the shadow rays at the edge of a light's shadow, at any bounce's hits, tested
  against what native's shadow rays from the neighbours meet first (Tables.blocked_unsure).

Each hands back, into the dict and key it was given, the pixels whose ray it cannot call
surely decided (numpy flat indices, in increasing order).
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from . import index_sets
from .formulas import NONE, ray_offset
from .kernel_cuts import kernel_inputs
from .near_edges import AROUND8, _bit, _pairs, reader
from .tables import _largest


class NearestRays:
    def __init__(self, geometry):
        self.geometry, self.tables, self.parts = geometry, geometry.tables, []

    def add(self, pixels, o, d, own, slot, other, into, key):
        """The rays of ``pixels`` (o + t*d; float32's hit ``own``, a file index) and their
        candidates ``other`` (of the ray ``slot``): ``into[key]`` gets the pixels of those
        Tables.nearest_unsure cannot call surely decided."""
        if dr.width(pixels):
            # (evaluated here: then run's copies are one compiled kernel whatever computed them)
            rays, (slot, other) = kernel_inputs(pixels, o, d, own), kernel_inputs(slot, other)
            self.parts.append((rays, slot, other, (into, key)))

    def run(self):
        if not self.parts:
            return
        rays = [dr.width(p[0][0]) for p in self.parts]
        candidates = [dr.width(p[1]) for p in self.parts]
        starts = _starts(rays)
        pixels, o, d, own = _joined([p[0] for p in self.parts], rays)
        slot, other = _joined([(p[1] + dr.opaque(mi.UInt32, int(at)), p[2])
                               for p, at in zip(self.parts, starts)], candidates)
        unsure, (ray, passed), own_test = self.tables.nearest_unsure(o, d, own, slot, other)
        if dr.width(ray):  # what lies across the edges of a triangle passed in front
            if self.tables.across is None:
                self.tables.across = AcrossEdges(self.geometry)
            width = [dr.width(ray)] * 3
            ray, across = _joined([(ray, c) for c in self.tables.across.of(passed)], width)
            unsure |= self.tables.nearest_unsure(o, d, own, ray, across, own_test)[0]
        at = dr.compress(unsure)
        if not dr.width(at):
            return
        found = np.asarray(dr.gather(mi.UInt32, pixels, at), dtype=np.int64)
        part = np.searchsorted(starts, np.asarray(at, dtype=np.int64), side="right") - 1
        for k, (_, _, _, (into, key)) in enumerate(self.parts):
            into[key] = found[part == k]


class AcrossEdges:
    """Geometry.across in Dr.Jit, per file index, filled in where asked (the triangles of
    another object beside a ray, a few thousand: the whole table took 0.5 s on 1M
    triangles)."""

    def __init__(self, geometry):
        self.geometry, count = geometry, int(geometry.starts[-1])
        self.table = dr.full(mi.UInt32, NONE, 3 * count)
        self.known = dr.zeros(mi.Bool, count)

    def of(self, prims):
        """The three triangles (NONE: none) across the edges of ``prims`` (file indices)."""
        new = dr.compress(~dr.gather(mi.Bool, self.known, prims))
        if dr.width(new):
            tri = index_sets.unique(np.asarray(dr.gather(mi.UInt32, prims, new), dtype=np.int64))
            rows = self.geometry.across(tri).astype(np.uint32)  # (-1: NONE)
            at = mi.UInt32(tri.astype(np.uint32))
            for k in range(3):
                dr.scatter(self.table, mi.UInt32(rows[:, k]), 3 * at + k)
            dr.scatter(self.known, True, at)
            dr.eval(self.table, self.known)
        return [dr.gather(mi.UInt32, self.table, 3 * prims + k) for k in range(3)]


class ShadowRays:
    def __init__(self, tables, scene):
        self.tables, self.scene, self.parts = tables, scene, []

    def add(self, recorded, lights, near, edges, width, height, leaves, into):
        """The shadow rays toward ``lights`` (those of the kernel's shadow word ``recorded``,
        per image pixel, of some hit, or its reader) of the pixels of ``near`` at the edge of
        the light's shadow (bit i of ``edges`` for the i-th light): ``into[light]`` gets the
        pixels of those not surely decided as float32 decided them. ``leaves(pixels)``:
        native's (direction, point, normal, size) where the rays start. The candidates are
        what the shadow rays of the pixel and its 8 neighbours hit first, cast again from
        native's points where float32 found them blocked (as shadows.decide casts them)."""
        entry = dr.arange(mi.UInt32, dr.width(near) * len(lights))
        count = dr.opaque(mi.UInt32, dr.width(near))  # (not a literal: one kernel for every pass)
        bit = entry // count
        at = entry - bit * count
        entries = dr.compress(_bit(dr.gather(mi.UInt32, edges, at), bit))
        if not dr.width(entries):
            return
        entry_bit = dr.gather(mi.UInt32, bit, entries)
        pixels = dr.gather(mi.UInt32, near, dr.gather(mi.UInt32, at, entries))
        slot, which, pixel, nb = _pairs(pixels, AROUND8, width, height)
        bit = dr.gather(mi.UInt32, entry_bit, slot)
        words = reader(recorded)

        def blocked_at(px):
            return _bit(words(px), bit)

        # the pairs that can tell: a blocked ray with itself, a free one with a blocked neighbour
        blocked = blocked_at(pixel)
        keep = dr.compress(dr.select(blocked, which == 0, blocked_at(nb)))
        if not dr.width(keep):
            return
        slot, which, pixel, nb, blocked, bit = (dr.gather(type(v), v, keep)
                                                for v in (slot, which, pixel, nb, blocked, bit))
        light = dr.gather(mi.Point3d, self.tables.light_table, bit + lights[0])
        pairs = kernel_inputs(slot, blocked, which == 0, light, leaves(pixel)[1],
                              *leaves(nb)[1:])
        self.parts.append((*kernel_inputs(pixels, entry_bit), pairs, lights, into))

    def run(self):
        if not self.parts:
            return
        tables = self.tables
        entries = [dr.width(p[0]) for p in self.parts]
        pairs = [dr.width(p[2][0]) for p in self.parts]
        starts = _starts(entries)
        pixels, entry_bit = _joined([p[:2] for p in self.parts], entries)
        slot, blocked, own, light, p, q, n, scale = _joined(
            [(part[2][0] + dr.opaque(mi.UInt32, int(at)), *part[2][1:])
             for part, at in zip(self.parts, starts)], pairs)
        occluder = _occluders(tables, self.scene, light, q, n, scale)
        to_light = light - p
        dist = dr.norm(to_light)
        l = to_light / dist
        unsure = tables.blocked_unsure(p + l * tables.epsilon, l, dist, blocked, occluder, own)
        mark = dr.zeros(mi.Bool, dr.width(pixels))
        dr.scatter(mark, True, slot, unsure)
        at = dr.compress(mark)
        if not dr.width(at):
            return
        found = np.asarray(dr.gather(mi.UInt32, pixels, at), dtype=np.int64)
        of = np.asarray(dr.gather(mi.UInt32, entry_bit, at))
        part = np.searchsorted(starts, np.asarray(at, dtype=np.int64), side="right") - 1
        for k, (_, _, _, lights, into) in enumerate(self.parts):
            for i, light in enumerate(lights):
                into[light] = index_sets.unique(found[(part == k) & (of == i)])


def _occluders(tables, scene, light, p, n, scale):
    """File index of what native's shadow ray toward ``light`` from native's point ``p``
    (normal ``n``, size ``scale``) meets first, found by float32 from a few roundings off the
    surface (shadows.decide's re-cast)."""
    to_light = light - p
    dist = dr.norm(to_light)
    l = to_light / dist
    offset = ray_offset(dr.maximum, tables.epsilon, _largest(p - tables.shift), scale,
                        dr.abs(dr.dot(n, l)))
    start = p + l * offset - tables.shift
    reach = dist - (offset - tables.epsilon)
    si = scene.ray_intersect(mi.Ray3f(mi.Point3f(start), mi.Vector3f(l), mi.Float(reach), 0.0,
                                      mi.Color0f()),
                             ray_flags=mi.RayFlags.Minimal, coherent=False)
    return tables.file_index(tables.hit_id(si.shape, si.prim_index, si.is_valid()))


def _starts(widths):
    """Where each of parts ``widths`` long starts once concatenated (numpy)."""
    return np.cumsum([0] + list(widths[:-1]))


def _joined(parts, widths):
    """The fields of ``parts`` (tuples of Dr.Jit arrays or 3-vectors, alike from part to part),
    part k ``widths[k]`` long, joined end to end field by field (a field of width 1 is
    broadcast: the camera's origin for every primary ray)."""
    if len(parts) == 1 and all(dr.width(f) == widths[0] for f in parts[0]):
        return tuple(parts[0])
    out = [dr.zeros(type(f), int(sum(widths))) for f in parts[0]]
    at = 0
    for part, width in zip(parts, widths):  # (the offset opaque: one kernel for every part)
        index = dr.arange(mi.UInt32, width) + dr.opaque(mi.UInt32, at)
        for joined, field in zip(out, part):
            dr.scatter(joined, field, index)
        at += width
    return tuple(out)
