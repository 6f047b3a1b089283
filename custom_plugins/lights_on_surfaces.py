"""Point lights on a surface, or in a triangle's plane: where native's shadow rays to a light
meet that surface at the light, or run along that plane, and which side of an edge they pass is
rounding, pixel by pixel, with no boundary to find. ``LightSurfaces`` (one per scene, built
from the Tables at the first use) finds those primitives in Dr.Jit, once; refine decides the
shadow rays they concern with them as candidates (watertight, shadows).
"""

import drjit as dr
import mitsuba as mi
import numpy as np

from . import index_sets
from .coplanar import plane_keys, unit_normals
from .tables import EDGE_ROUNDINGS, _largest, _point


def of(tables):
    """The scene's LightSurfaces (built at the first use)."""
    if tables.light_surfaces is None:
        tables.light_surfaces = LightSurfaces(tables)
    return tables.light_surfaces


class LightSurfaces:
    def __init__(self, tables):
        self.tables = tables
        self._at_lights = None
        self._plane_flags = {}  # on_light_planes' tables, per light
        self._plane_candidates = {}  # plane_candidates', per light

    def at_lights(self):
        """Per light, the file indices (numpy) of the primitives whose surface passes within
        EDGE_ROUNDINGS float32 roundings of it, and of those touching the plane of such a
        triangle (a vertex or an edge in it, not all three): native's shadow rays to a light
        on a surface meet that surface at the light, those from its plane run along it, and
        which side of an edge they pass there is rounding (once per scene)."""
        lights = self.tables.lights
        if self._at_lights is None and not dr.width(self.tables.radius):  # (no primitives)
            self._at_lights = [np.zeros(0, dtype=np.int64) for _ in lights]
            self._in_light_planes = list(self._at_lights)
        if self._at_lights is None:
            a, b, c, radius, size = every = self._every()
            n = dr.cross(b - a, c - a)
            near, planes = [], []
            for light in lights:
                at = _point(light)
                reach = EDGE_ROUNDINGS * 2.0 ** -24 * dr.maximum(
                    size, _largest(at - self.tables.shift))
                plane = dr.abs(dr.dot(at - a, n)) <= reach * dr.norm(n)
                box = dr.all((at >= dr.minimum(a, dr.minimum(b, c)) - reach)
                             & (at <= dr.maximum(a, dr.maximum(b, c)) + reach))
                ball = dr.abs(dr.norm(at - a) - radius) <= reach
                near.append(dr.select(radius > 0, ball, plane & box))
                planes.append(plane & (radius == 0))
            dr.eval(near, planes)
            self._at_lights, self._in_light_planes = [], []
            for x, y in zip(near, planes):
                through = np.flatnonzero(np.asarray(x))
                touching = self._touching(*every, self._planes(through))
                self._at_lights.append(index_sets.unique(np.concatenate([through] + touching)))
                self._in_light_planes.append(np.flatnonzero(np.asarray(y)))
        return self._at_lights

    def plane_candidates(self, k):
        """The primitives touching a plane that holds light ``k`` (an edge or a vertex in it)
        between that plane's triangles (in_light_planes) and the light, as numpy file
        indices: the shadow rays along that plane may meet one by rounding (a kernel over
        every primitive, at the first call per light)."""
        if k not in self._plane_candidates:
            planes = self._planes(self.in_light_planes()[k], self.tables.lights[k])
            self._plane_candidates[k] = index_sets.unique(np.concatenate(
                [np.zeros(0, dtype=np.int64)] + self._touching(*self._every(), planes)))
        return self._plane_candidates[k]

    def _every(self):
        """Every primitive's corners, radius and size (its largest coordinate), Dr.Jit."""
        # (+ an opaque 0: gathers, not loads, whose code would carry the alignment of the
        # numpy buffer an array came from, and so differ between runs)
        every = dr.arange(mi.UInt32, dr.width(self.tables.radius)) + dr.opaque(mi.UInt32, 0)
        a, b, c, radius = self.tables.primitive(every, True)
        shift = self.tables.shift
        size = dr.maximum(_largest(a - shift), dr.maximum(_largest(b - shift),
                                                          _largest(c - shift)))
        return a, b, c, radius, size

    def in_light_planes(self):
        """Per light, the file indices (numpy) of the triangles whose plane holds it (within
        EDGE_ROUNDINGS float32 roundings), on them or not: the shadow rays from such a
        triangle to that light run along its plane, and float32's meet it by rounding."""
        self.at_lights()
        return self._in_light_planes

    def on_light_planes(self, prims):
        """Per light, the pixels (numpy) whose recorded primary hit (``prims``: hit ids, per
        image pixel) is one of its in_light_planes triangles."""
        out = []
        for k, tris in enumerate(self.in_light_planes()):
            if k not in self._plane_flags:  # (a table over hit ids; a last entry for a miss)
                on_file = np.zeros(int(self.tables.file_np.max()) + 2, dtype=bool)
                on_file[tris] = True
                self._plane_flags[k] = mi.Bool(on_file[self.tables.file_np]) if len(tris) else None
            flag = self._plane_flags[k]
            out.append(np.zeros(0, dtype=np.int64) if flag is None else np.asarray(
                dr.compress(dr.gather(mi.Bool, flag, self.tables._entry(prims))), dtype=np.int64))
        return out

    def _planes(self, prims, light=None):
        """The distinct planes (a point, a unit normal; numpy) of the triangles among ``prims``;
        with ``light``, each with the box of its triangles and the light (low, high)."""
        if not len(prims):
            return []
        a, b, c, radius = self.tables.primitive(mi.UInt32(prims.astype(np.uint32)), True)
        a, b, c = (np.stack([np.asarray(v.x), np.asarray(v.y), np.asarray(v.z)], axis=1)
                   for v in (a, b, c))
        n = unit_normals(a, b, c)
        keep = (np.asarray(radius) == 0) & np.isfinite(n[:, 0])
        a, b, c, n = a[keep], b[keep], c[keep], n[keep]
        key = plane_keys(a, b, c)  # (one plane per key)
        rows = {}
        for k, row in enumerate(map(tuple, key)):
            rows.setdefault(row, []).append(k)
        if light is None:
            return [(a[k[0]], n[k[0]]) for k in rows.values()]
        corners = [np.concatenate([a[k], b[k], c[k], [light]]) for k in rows.values()]
        return [(a[k[0]], n[k[0]], x.min(axis=0), x.max(axis=0))
                for k, x in zip(rows.values(), corners)]

    def _touching(self, a, b, c, radius, size, planes):
        """Per plane of ``planes`` (_planes'), the file indices of the primitives with one or
        two vertices in it (a sphere: touching it), within EDGE_ROUNDINGS float32 roundings,
        and where the plane has a box, whose own box meets it (one kernel for them all)."""
        masks = []
        for plane in planes:
            point, normal = (_point(x) for x in plane[:2])
            reach = EDGE_ROUNDINGS * 2.0 ** -24 * dr.maximum(
                size, _largest(point - self.tables.shift))
            on = [dr.abs(dr.dot(v - point, normal)) <= reach for v in (a, b, c)]
            count = sum(dr.select(x, 1, 0) for x in on)
            ball = dr.abs(dr.abs(dr.dot(a - point, normal)) - radius) <= reach
            mask = dr.select(radius > 0, ball, (count > 0) & (count < 3))
            if len(plane) > 2:
                lo, hi = (_point(x) for x in plane[2:])
                mask &= dr.all((dr.maximum(a, dr.maximum(b, c)) + radius >= lo - reach)
                               & (dr.minimum(a, dr.minimum(b, c)) - radius <= hi + reach))
            masks.append(mask)
        dr.eval(masks)
        return [np.flatnonzero(np.asarray(m)) for m in masks]
