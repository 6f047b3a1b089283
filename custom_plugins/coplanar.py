"""Triangles of different objects that overlap in one plane: a tile lying on a floor, a box
standing on it. There native's ray meets both at one t, nearer by a rounding or first in the
file, and float32's pick is its own, pixel by pixel, with no boundary to find (z-fighting).

``Coplanar`` (one per scene, numpy) groups the triangles of single #Triangle objects and of
meshes of up to 2,000 triangles by plane, finds the pairs of other objects' triangles whose
interiors overlap in it, and gives refine's host tests those partners as candidates
(``overlapping``); ``select`` (Dr.Jit) finds the rays whose native hit lies where its
triangle has such a partner, for refine to decide.
"""

import functools

import drjit as dr
import mitsuba as mi
import numpy as np

from .boxes import PAIRS_AT_ONCE, in_box, points_in_boxes
from .formulas import NONE
from .geometry import _cross, _dot
from .native_chain import bounce_points, files_at, native_points

LARGEST_MESH = 2_000  # (the box tests are per answer and triangle of the plane)


def of(geometry):
    """The geometry's Coplanar (built at the first use)."""
    if geometry.coplanar is None:
        geometry.coplanar = Coplanar(geometry)
    return geometry.coplanar


class Coplanar:
    def __init__(self, geometry):
        self.geometry = geometry
        self._tables = None  # select's Dr.Jit copies of ``boxes``

    @functools.cached_property
    def planes(self):
        """Per plane (plane_keys) that triangles of two objects or more lie in: (their
        objects, the triangles (file indices), their boxes' low and high corners)."""
        g = self.geometry
        singles = np.flatnonzero(g.kinds == 0)[:len(g.objects)]
        parts = [(singles, g.starts[singles], g.single[singles])]
        parts += [(np.full(len(data[0]), k), g.starts[k] + np.arange(len(data[0])),
                   np.asarray(data[0]) - g.base)
                  for k, (what, *data) in enumerate(g.objects)
                  if what == "mesh" and 0 < len(data[0]) <= LARGEST_MESH]
        objects, files, corners = (np.concatenate(x) for x in zip(*parts))
        if not len(files):
            return {}
        a, b, c = (g.vertices[corners[:, j]] for j in range(3))
        keys = plane_keys(a, b, c)
        order = np.lexsort(keys.T[::-1])
        keys, objects, files = keys[order], objects[order], files[order]
        lo = np.minimum(a, np.minimum(b, c))[order]
        hi = np.maximum(a, np.maximum(b, c))[order]
        # runs of one plane (a NaN key, a degenerate triangle, is a run of its own)
        starts = np.flatnonzero(np.concatenate([[True], (keys[1:] != keys[:-1]).any(axis=1)]))
        shared = np.minimum.reduceat(objects, starts) != np.maximum.reduceat(objects, starts)
        ends = np.append(starts[1:], len(keys))
        return {tuple(keys[i]): (objects[i:j], files[i:j], lo[i:j], hi[i:j])
                for i, j in zip(starts[shared], ends[shared])}

    def overlapping(self, slots, prims, points):
        """(slot, triangle) pairs: for answers ``prims`` (file indices) at ``points``, the
        triangles of other objects in the answer's plane that hold the point (within 1e-9 of
        the coordinates: native's test decides it)."""
        out = [(slots[:0], prims[:0])]
        if not self.planes:
            return out[0]
        g = self.geometry
        kind, corners, obj = g.corners(prims)
        triangle = np.flatnonzero(kind == 0)
        keys = np.full((len(prims), 4), np.nan)
        keys[triangle] = plane_keys(*(g.vertices[corners[triangle, j]] for j in range(3)))
        for key in set(map(tuple, keys)) & self.planes.keys():
            objects, files, lo, hi = self.planes[key]
            at = np.flatnonzero((keys == key).all(axis=1))
            # the plane's common box first, then each triangle's, some rows at a time
            at = at[in_box(points[at], lo.min(axis=0), hi.max(axis=0))]
            for row, col in points_in_boxes(points[at], lo, hi):
                row = at[row]
                other = objects[col] != obj[row]
                row, col = row[other], col[other]
                holds = _contains(g.prims(files[col])[1:], points[row])
                out.append((slots[row[holds]], files[col[holds]]))
        return tuple(np.concatenate(x) for x in zip(*out))

    @functools.cached_property
    def boxes(self):
        """(triangles (file indices), low and high corners): per triangle that another
        object's triangle in its plane overlaps (their insides meet, not only an edge), the
        box of where they may (the partners' boxes within its own)."""
        found = [(np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)))]
        for objects, tris, lo, hi in self.planes.values():
            for i, j in _box_pairs(objects, lo, hi):
                meet = _insides_meet(*(self.geometry.prims(tris[k])[1:] for k in (i, j)))
                i, j = i[meet], j[meet]
                i, j = np.concatenate([i, j]), np.concatenate([j, i])  # (each gets a box)
                found.append((tris[i], np.maximum(lo[i], lo[j]), np.minimum(hi[i], hi[j])))
        files, lo, hi = (np.concatenate(x) for x in zip(*found))
        if not len(files):
            return files, lo, hi
        # one box per triangle: the union of its partners'
        order = np.argsort(files, kind="stable")
        files, lo, hi = files[order], lo[order], hi[order]
        starts = np.flatnonzero(np.concatenate([[True], files[1:] != files[:-1]]))
        return files[starts], np.minimum.reduceat(lo, starts), np.maximum.reduceat(hi, starts)

    def select(self, pixels, files, points_at):
        """The ``pixels`` (Dr.Jit, their rays' hits at file indices ``files``, NONE: none)
        whose native hit point (``points_at(pixels)``, Float64) lies in its triangle's
        overlap box (``boxes``): numpy flat pixel indices."""
        tris, lo, hi = self.boxes
        if not len(tris):
            return np.zeros(0, dtype=np.int64)
        if self._tables is None:
            slot = np.full(self.geometry.starts[-1] + 1, NONE, dtype=np.uint32)
            slot[tris] = np.arange(len(tris), dtype=np.uint32)
            self._tables = (mi.UInt32(slot), mi.Float64(lo.ravel()), mi.Float64(hi.ravel()))
        table, low, high = self._tables
        slot = dr.gather(mi.UInt32, table, dr.minimum(files, len(table) - 1))
        at = dr.compress(slot != NONE)
        if not dr.width(at):
            return np.zeros(0, dtype=np.int64)
        pixels, slot = dr.gather(mi.UInt32, pixels, at), dr.gather(mi.UInt32, slot, at)
        p = points_at(pixels)
        lo, hi = (dr.gather(mi.Point3d, x, slot) for x in (low, high))
        pad = 1e-9 * (dr.maximum(dr.maximum(dr.abs(p.x), dr.abs(p.y)), dr.abs(p.z)) + 1.0)
        inside = mi.Bool(True)
        for axis in range(3):
            inside &= (p[axis] >= lo[axis] - pad) & (p[axis] <= hi[axis] + pad)
        return np.asarray(dr.gather(mi.UInt32, pixels, dr.compress(inside)), dtype=np.int64)


def on_overlaps(geometry, hits, width, height):
    """The rays whose native hit may be another object's triangle in the same plane (select):
    {"primary": pixels, "reflections": pixels (bounce 1), "bounces": {k: pixels} (2..D)},
    numpy flat pixel indices; nothing where no triangles overlap so."""
    found = {"primary": np.zeros(0, dtype=np.int64), "reflections": np.zeros(0, dtype=np.int64),
             "bounces": {}}
    overlaps, tables = of(geometry), geometry.tables
    if not len(overlaps.boxes[0]):
        return found
    every = dr.arange(mi.UInt32, width * height)
    found["primary"] = overlaps.select(
        every, files_at(tables, hits.prims, every),
        lambda px: native_points(tables, px, files_at(tables, hits.prims, px))[1])
    if hits.reflected is None:
        return found
    found["reflections"] = overlaps.select(
        every, files_at(tables, hits.reflected, every),
        lambda px: bounce_points(tables, hits, px, 1)[1])
    later = 0 if hits.deep is None else dr.width(hits.deep) // (width * height)
    for k in range(2, later + 2):
        found["bounces"][k] = overlaps.select(
            every, files_at(tables, hits.deep, hits.deep_entry(every, k)),
            lambda px: bounce_points(tables, hits, px, k)[1])
    return found


def _box_pairs(objects, lo, hi):
    """Every pair (i, j) of rows of different objects whose boxes meet (padded as in_box),
    some at a time: the boxes in the order of their low x, each against those that start
    before it ends."""
    pad = 1e-9 * (np.maximum(np.abs(lo).max(axis=1), np.abs(hi).max(axis=1)) + 1.0)
    order = np.argsort(lo[:, 0], kind="stable")
    ends = np.searchsorted(lo[order, 0], hi[order, 0] + pad[order], "right")
    count = np.maximum(ends - np.arange(1, len(order) + 1), 0)
    cuts = np.searchsorted(np.cumsum(count),
                           np.arange(PAIRS_AT_ONCE, count.sum(), PAIRS_AT_ONCE))
    for rows in np.split(np.arange(len(order)), cuts):
        n = count[rows]
        i = np.repeat(rows, n)
        j = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + i + 1
        i, j = order[i], order[j]
        meet = (objects[i] != objects[j]) & ((lo[i] <= hi[j] + pad[i, None])
                                             & (lo[j] <= hi[i] + pad[i, None])).all(axis=1)
        yield i[meet], j[meet]


def _insides_meet(first, second):
    """Whether the insides of coplanar triangles meet, pair by pair (``first``, ``second``:
    (a, b, c), (P, 3) each): no edge of either is a separating line (touching at an edge or
    a vertex is not meeting), in the plane's two axes besides its normal's largest."""
    u, v = _plane_axes(first)
    flat = [[(_pick(p, u), _pick(p, v)) for p in tri] for tri in (first, second)]
    scale = 1.0 + np.max([np.abs(c) for tri in flat for p in tri for c in p], axis=0)
    apart = np.zeros(len(u), dtype=bool)
    for tri in flat:
        for k in range(3):
            (x0, y0), (x1, y1) = tri[k], tri[(k + 1) % 3]
            mx, my = y0 - y1, x1 - x0  # (the edge's normal)
            s, t = ([px * mx + py * my for px, py in side] for side in flat)
            tol = 1e-9 * scale * np.maximum(np.abs(mx), np.abs(my))  # (of the projections')
            (s_lo, s_hi), (t_lo, t_hi) = _span(s), _span(t)
            apart |= (s_hi <= t_lo + tol) | (t_hi <= s_lo + tol)
    return ~apart


def _span(values):
    """(min, max) of three arrays, element by element."""
    return (np.minimum(np.minimum(values[0], values[1]), values[2]),
            np.maximum(np.maximum(values[0], values[1]), values[2]))


def _contains(corners, points):
    """Whether each triangle (``corners``: a, b, c, (P, 3) each) holds the point of its row
    in its plane's two axes, its edges widened by 1e-9 of the coordinates."""
    u, v = _plane_axes(corners)
    (ax, ay), (bx, by), (cx, cy) = ((_pick(p, u), _pick(p, v)) for p in corners)
    px, py = _pick(points, u), _pick(points, v)
    scale = 1.0 + np.max(np.abs([ax, ay, bx, by, cx, cy, px, py]), axis=0)
    sides = [(x1 - x0) * (py - y0) - (y1 - y0) * (px - x0)
             for (x0, y0), (x1, y1) in (((ax, ay), (bx, by)), ((bx, by), (cx, cy)),
                                        ((cx, cy), (ax, ay)))]
    tol = 1e-9 * scale * scale  # (the sides are products of two coordinates)
    return np.all([e >= -tol for e in sides], axis=0) | np.all([e <= tol for e in sides], axis=0)


def _plane_axes(corners):
    """The two axes (per row) besides the largest of the triangles' normal."""
    a, b, c = corners
    drop = np.abs(_cross(b - a, c - a)).argmax(axis=1)
    return np.where(drop == 0, 1, 0), np.where(drop == 2, 1, 2)


def _pick(values, axis):
    """values[row, axis[row]]."""
    return np.take_along_axis(values, axis[:, None], axis=1)[:, 0]


def plane_keys(a, b, c):
    """Per triangle a, b, c ((T, 3) each): its plane as (unit normal, as unit_normals; offset),
    rounded to 9 decimals (NaN: a degenerate triangle)."""
    normal = unit_normals(a, b, c)
    return np.round(np.concatenate([normal, _dot(a, normal)[:, None]], axis=1), 9)


def unit_normals(a, b, c):
    """Per triangle a, b, c ((T, 3) each): its unit normal, the largest component positive
    (one sign per plane; NaN: a degenerate triangle)."""
    n = _cross(b - a, c - a)
    size = np.sqrt(_dot(n, n))
    with np.errstate(divide="ignore", invalid="ignore"):
        normal = n / np.where(size > 0, size, np.nan)[:, None]
    rows = np.arange(len(n))
    return normal * np.sign(normal[rows, np.abs(np.nan_to_num(normal)).argmax(axis=1)])[:, None]
