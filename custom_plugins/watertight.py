"""The native tracer's edge decisions for primary, shadow and mirror rays, after the float32
pass.

Embree (float32) and the native tracer's watertight double-precision test (native/bvh.h) decide
a ray that passes within float32 rounding of an edge differently: through a shared edge the
other triangle, at a silhouette the surface behind. Where that matters the image shows it as a
boundary: between shapes (one Mitsuba shape per material, one per sphere), or between two
flat-shaded triangles of one shape (a seam). While tracing, the kernel records per pixel what
its primary ray and every mirror bounce hit and, per light and hit, whether the shadow ray was
blocked and whether the light adds half a level or more there (near_edges.Hits). Then:

1. near_edges.select (Dr.Jit, all threads) finds the boundary rays: a pixel whose primary hit
   is another shape than a 4-neighbour's (or another triangle, where the ray passes within a
   few float32 roundings of an edge of its own), whose shadow differs from an 8-neighbour's
   where the light matters, whose first reflected hit differs likewise (or on the image's
   border); deep_edges.select the same at bounces 2..D. edge_passes tests them all, one pass
   per kind of ray, against the primitives each and its neighbours hit with native's own test
   and a margin, and keeps only the rays it cannot call surely decided: on demo, 1 of about
   15,000. coplanar.on_overlaps adds the rays whose native hit lies where another object's
   triangle overlaps its own in one plane (a tile on a floor), where no boundary shows.
2. refine decides those on the host exactly as native does: the native ray, built in double in
   the file's own coordinates; the sheared edge test with exact signs; Moller-Trumbore's t; the
   smaller positive sphere root; ties to the first primitive in the file. The candidates are
   the primitives the ray and its neighbours hit; where the ray passes within rounding of an
   edge, also the triangles sharing a vertex with it, and what lies behind that edge. A pixel
   whose answer changes makes its neighbours boundary pixels too (up to ROUNDS times).
   Shadow rays are native's (shadows.py): from native's primary hit, and from each mirror
   bounce's hit where that bounce's shadows have an edge. The first mirror bounce is
   native's reflected ray among the neighbours' reflected hits.
3. Every pixel whose answer changed is traced again (retrace), with native's answers forced:
   its hits, shadows and reflected rays at every bounce (deep_bounces decides bounces 2..D).

``Geometry`` (built by ceng2mi.render.engine from the scene model) holds what this needs: the
primitives in double in file order, which Mitsuba shape and primitive each one is, the camera.
"""

import numpy as np

from . import (coplanar, deep_bounces, deep_edges, edge_passes, index_sets, lights_on_surfaces,
               near_edges, shadows)
from .formulas import LIGHTS_PER_WORD, NONE
from .geometry import native_rays
from .host_tests import _around, _decide_pixels, _decide_rays
from .retrace import retrace, write_pixels
from .tables import Tables

ROUNDS = 4


def tables(integrator, scene):
    """The scene's tables.Tables (built at the first render)."""
    geometry = integrator.watertight
    if geometry.tables is None:
        geometry.tables = Tables(geometry, scene)
    return geometry.tables


class _HostHits:
    """numpy copies of a near_edges.Hits for the host decisions: ``file_at(pixels)`` (the
    primary hit's file index, -1: a miss), ``blocked[k][pixels]`` (light k's shadow ray blocked),
    ``matters(k, pixels)``, ``mirror(pixels)`` (a first bounce was cast) and
    ``reflected_file(pixels)`` (its hit's file index, -1: a miss)."""

    def __init__(self, tables, hits):
        self.tables = tables
        self.prims = np.asarray(hits.prims)
        self.reflected = None if hits.reflected is None else np.asarray(hits.reflected)
        self.words = [np.asarray(w) for w in hits.words]
        self.reflected_words = [np.asarray(w) for w in hits.reflected_words]
        self.deep_words = [np.asarray(w) for w in hits.deep_words]
        self.blocked = [near_edges.Bit(self.words[k // LIGHTS_PER_WORD], k % LIGHTS_PER_WORD)
                        for k in range(hits.lights)]

    def bounce_words(self, bounce, depth):
        """The shadow words at mirror bounce ``bounce``'s hit, per pixel (0: no hit)."""
        if bounce == 1:
            return self.reflected_words
        return [w.reshape(-1, depth - 1)[:, bounce - 2] for w in self.deep_words]

    def file_at(self, pixels):
        """The file index of the primary hit at ``pixels`` (-1: a miss)."""
        return self.tables.file_np[np.minimum(self.prims[pixels], self.tables.count)]

    def matters(self, k, pixels):
        return near_edges._bit(self.words[k // LIGHTS_PER_WORD][pixels],
                               LIGHTS_PER_WORD + k % LIGHTS_PER_WORD)

    def mirror(self, pixels):
        return self.reflected[pixels] != NONE

    def reflected_file(self, pixels):
        return self.tables.file_np[np.minimum(self.reflected[pixels], self.tables.count)]

    def object(self, ids):
        return self.tables.object_np[np.minimum(ids, self.tables.count)]


def refine(integrator, scene, image, hits, width, height):
    """``image`` (mi.TensorXf, H x W x 3, changed in place and returned) with the boundary
    pixels decided as native does; ``hits``: the kernel's answers (retrace.packed_hits,
    evaluated). Only the rays near_edges cannot call surely decided are decided here (all at a
    boundary without ``integrator.edge_prefilter``). A pixel whose decision changes makes its
    neighbours boundary pixels too (up to ROUNDS times); then the shadow rays are decided,
    and every pixel whose answer changed is traced again."""
    geometry = integrator.watertight
    if integrator.edge_prefilter:
        # every bounce's rays picked, then each kind tested in one pass
        passes = edge_passes.NearestRays(geometry), \
            edge_passes.ShadowRays(geometry.tables, scene)
        selected = near_edges.select(geometry.tables, hits, width, height, *passes)
        selected["bounces"], deep_shadows = deep_edges.select(geometry.tables, hits, width,
                                                              height, *passes)
        selected["bounce shadows"].update(deep_shadows)
        for rays in passes:
            rays.run()
    host = _HostHits(geometry.tables, hits)
    if not integrator.edge_prefilter:
        selected = near_edges.every_boundary(host, width, height)
    # and where another object's triangle lies in the hit's plane over it (no boundary shows)
    overlaps = coplanar.on_overlaps(geometry, hits, width, height)
    for kind in ("primary", "reflections"):
        selected[kind] = index_sets.union(selected[kind], overlaps[kind])
    for k, px in overlaps["bounces"].items():
        if selected.get("bounces") is not None:
            selected["bounces"][k] = index_sets.union(selected["bounces"].get(k, px[:0]), px)
    kinds = integrator.edge_decisions
    # every lit pixel's shadow rays to a light on a surface, or all where epsilon is rounding;
    # to a light in a triangle's plane, those of the pixels on that triangle
    lights = lights_on_surfaces.of(geometry.tables)
    everywhere = [geometry.self_test_unsure or len(s) > 0 for s in lights.at_lights()]
    on_planes = lights.on_light_planes(hits.prims) \
        if any(len(p) for p in lights.in_light_planes()) else None
    if any(everywhere):
        lit = np.flatnonzero(host.file_at(np.arange(width * height)) >= 0)
    for k, edge in enumerate(selected["shadows"]):
        more = lit if everywhere[k] else None if on_planes is None else on_planes[k]
        if more is not None and len(more):
            selected["shadows"][k] = index_sets.union(edge, more[host.matters(k, more)])
    if "primary" not in kinds:
        selected["primary"] = selected["primary"][:0]
    integrator.edge_counts = {"primary": len(selected["primary"]),
                              "shadow": sum(len(x) for x in selected["shadows"]),
                              "mirror": len(selected["reflections"])}
    known = deep_bounces.Decided()  # native's primary hits where decided

    def hits_at(px):
        decided = known[px]
        return np.where(decided != deep_bounces.UNDECIDED, decided, host.file_at(px))

    pixels, chosen, best_t, own = _refine_primary(geometry, scene, hits_at, host.file_at, known,
                                                   selected["primary"], width, height)
    changed = chosen != own
    miss = pixels[changed & (chosen < 0)]
    if len(miss):
        write_pixels(image, miss, np.tile(np.asarray(integrator.background, dtype=np.float32), (len(miss), 1)))
    redo = changed & (chosen >= 0)
    redo_px, redo_prim, redo_t = pixels[redo], chosen[redo], best_t[redo]
    mirrored = None
    if host.reflected is not None and "mirror" in kinds:
        mirrored = _decide_reflections(geometry, scene, selected["reflections"], host, hits_at,
                                       width, height)
        redo_px, redo_prim, redo_t = (np.concatenate(x) for x in zip(
            (redo_px, redo_prim, redo_t), mirrored[:3]))
    bounces = None
    if host.reflected is not None and "mirror" in kinds:
        # every bounce's chain (the first bounce's decisions, then bounces 2..D decided)
        bounces = deep_bounces.Bounces(geometry.tables, host.reflected,
                                       None if hits.deep is None else np.asarray(hits.deep),
                                       integrator._depth())
        bounces.decided[1][mirrored[0]] = mirrored[3]
        bent = deep_bounces.decide(geometry, scene, bounces, hits_at, pixels[changed], width,
                                   height, selected.get("bounces"))
        integrator.edge_counts["deep"] = len(bent)
        bent = index_sets.difference(bent, redo_px)
        bent = bent[hits_at(bent) >= 0]
        if len(bent):
            o, d = native_rays(geometry.camera, bent)
            t_bent, _, _ = deep_bounces.reflect(geometry, o, d, hits_at(bent))
            redo_px, redo_prim, redo_t = (np.concatenate(x) for x in zip(
                (redo_px, redo_prim, redo_t), (bent, hits_at(bent), t_bent)))
        mirrored = (bounces, hits_at)
    force = None
    blocked = host.blocked if "shadow" in kinds else []
    at_bounce = {}  # mirror bounce k -> (pixels, their shadows there decided: (L, K))
    if blocked and bounces is not None and hits.reflected_words:
        # each bounce's shadow rays (1, then 2..D where recorded): at their shadows' edges, and
        # wherever the pixel is re-traced (a pixel a later bounce adds keeps the kernel's)
        last = bounces.depth if host.deep_words else 1
        for k in range(1, last + 1):
            rp, decided_k, count = shadows.decide_bounce(
                geometry, scene, host.bounce_words(k, bounces.depth), bounces, k, hits_at,
                redo_px, width, height, selected.get("bounce shadows", {}).get(k))
            name = "reflected shadow" if k == 1 else "deep shadow"
            integrator.edge_counts[name] = integrator.edge_counts.get(name, 0) + count
            new = rp[~index_sets.member(rp, redo_px)]
            if len(new):
                t_new, _, _ = deep_bounces.reflect(geometry, *native_rays(geometry.camera, new),
                                                   hits_at(new))
                redo_px, redo_prim, redo_t = (np.concatenate(x) for x in zip(
                    (redo_px, redo_prim, redo_t), (new, hits_at(new), t_new)))
            at_bounce[k] = (rp, decided_k)
    if blocked:
        # the re-traced pixels' kernel shadows may belong to another hit: always decided
        sp, sprim, st, decided = shadows.decide(geometry, scene, blocked, selected["shadows"],
                                                hits_at, redo_px, width, height)
        again = index_sets.member(sp, redo_px) | shadows.at_a_light(geometry, sp, st)
        added = ~again
        for light, was in zip(decided, blocked):
            again |= light != was[sp]
        added = sp[added & again]
        redo_px, redo_prim, redo_t = sp[again], sprim[again], st[again]
        force = decided[:, again]
        # the pixels re-traced for their primary shadows alone: their bounces' shadow rays,
        # cast again from native's chain, are native's too
        for k, (rp, decided_k) in (at_bounce.items() if len(added) else ()):
            more, answers = shadows.bounce_answers(
                geometry, scene, host.bounce_words(k, bounces.depth), bounces, k, hits_at, added,
                width, height)
            order = np.argsort(np.concatenate([rp, more]), kind="stable")
            at_bounce[k] = (np.concatenate([rp, more])[order],
                            np.concatenate([decided_k, answers], axis=1)[:, order])
    redo_px, first = np.unique(redo_px, return_index=True)
    redo_prim, redo_t = redo_prim[first], redo_t[first]
    if force is not None:
        force = force[:, first]
    # (use, answers) per re-traced pixel at each bounce: bounce 1's, then 2..D's as (K, D - 1)
    at_bounce = {k: _per_pixel(redo_px, *found, len(blocked)) for k, found in at_bounce.items()}
    force1 = at_bounce.pop(1, None)
    force_deep = None
    if at_bounce:
        force_deep = tuple(np.stack([at_bounce[k][j] for k in sorted(at_bounce)], axis=-1)
                           for j in (0, 1))
    if len(redo_px):
        retrace(integrator, scene, image, redo_px, redo_prim, redo_t, force, mirrored, force1,
                 force_deep)
    return image


def _per_pixel(pixels, decided_at, decided, lights):
    """(use (K,), answers (L, K)) at ``pixels`` of the shadow answers ``decided`` ((L, J))
    made at the sorted pixels ``decided_at`` (J,); unused where a pixel has none."""
    if not len(decided_at):
        return np.zeros(len(pixels), dtype=bool), np.zeros((lights, len(pixels)), dtype=bool)
    at = np.minimum(np.searchsorted(decided_at, pixels), len(decided_at) - 1)
    use = decided_at[at] == pixels
    return use, decided[:, at] & use


def _refine_primary(geometry, scene, hits_at, float32_at, known, pixels, width, height):
    """(pixels, native's file index or -1, its t, Embree's file index) of the primary rays
    decided again: ``pixels``, then the neighbours of those that changed, decided before or
    not (a neighbour's new answer is a new candidate), each pixel's last decision."""
    all_pixels, all_chosen, all_t = [pixels[:0]], [pixels[:0]], [np.zeros(0)]
    for _ in range(ROUNDS if len(pixels) else 0):
        before = hits_at(pixels).copy()
        chosen, best_t = _decide_pixels(geometry, scene, pixels, hits_at, width, height)
        all_pixels.append(pixels), all_chosen.append(chosen), all_t.append(best_t)
        known[pixels] = chosen  # neighbours decided later see native's answers
        moved = pixels[chosen != before]
        nxt = index_sets.unique(_around(moved, width, height)[:, 1:].ravel())
        pixels = index_sets.difference(nxt, moved)
        if not len(pixels):
            break
    pixels, chosen, best_t = (np.concatenate(x)[::-1] for x in (all_pixels, all_chosen, all_t))
    pixels, last = np.unique(pixels, return_index=True)
    return pixels, chosen[last], best_t[last], float32_at(pixels)


def _decide_reflections(geometry, scene, pixels, host, hits_at, width, height):
    """Native's first mirror bounce for the mirror ``pixels`` (``host``: _HostHits): (pixels
    whose answer is not Embree's, their primary hit's file index, its native t, native's
    reflected hit or -1, its t, native's reflected ray: origin, direction). The
    ray is native's: n at p = o + t*d, r = d - 2 (d.n) n, origin p + r*eps; its candidates are
    what the pixel's and its 4 neighbours' reflected rays hit."""
    pixels = pixels[hits_at(pixels) >= 0]
    none = pixels[:0]
    if not len(pixels):
        return none, none, np.zeros(0), none, np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3))
    around = _around(pixels, width, height)
    ring = index_sets.unique(around)
    ring = ring[host.mirror(ring) & (hits_at(ring) >= 0)]
    ring_prim = hits_at(ring)
    reflected = host.reflected_file(ring).astype(np.int64)
    t, origin, r = deep_bounces.reflect(geometry, *native_rays(geometry.camera, ring), ring_prim)
    slot = np.minimum(np.searchsorted(ring, around), len(ring) - 1)
    present = ring[slot] == around
    row = slot[:, 0]
    hits = np.where(present, reflected[slot], reflected[row][:, None])  # (no mirror: no say)
    chosen, nearest, _ = _decide_rays(geometry, scene, (origin[row], r[row]), hits)
    moved = chosen != hits[:, 0]
    row = row[moved]
    return (pixels[moved], ring_prim[row], t[row], chosen[moved], nearest[moved], origin[row], r[row])
