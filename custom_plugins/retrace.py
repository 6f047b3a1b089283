"""watertight.refine's last step: every pixel whose answer changed traced again, by the
render's own kernel, with native's answers forced on it.

The ray starts just before native's hit on native's primary ray, nudged into the chosen
primitive (or is given the background); it gets native's hit point and normal, native's shadow
answers at the primary hit and at every bounce's, and native's reflected ray at every bounce
(deep_bounces). Where float32 still meets another primitive than native's at some bounce (a
face behind another at exactly native's t, a tile lying on a floor: ties native gives to the
first in the file), a second pass forces native's hits themselves at every bounce
(forced_inputs.forced_hits).
"""

import functools

import drjit as dr
import mitsuba as mi
import numpy as np

from . import deep_bounces, near_edges
from .formulas import NONE
from .geometry import _dot, native_normals, native_rays
from .host_tests import vectors
from .kernel_cuts import kernel_inputs, kernel_outputs


def packed_hits(integrator):
    """What the kernel recorded for refine while tracing (near_edges.Hits, not yet evaluated)."""
    lights = len(integrator.watertight.lights)
    return near_edges.Hits(integrator.primary_hit, integrator.first_hit,
                           integrator.shadow_words if lights else [], lights, integrator.t.deep,
                           integrator.reflected_words if lights else [],
                           integrator.t.deep_words or [])


def retrace(integrator, scene, image, pixels, prims, t_hit, force, mirrored, force1=None,
            force_deep=None):
    """Trace ``pixels`` again from just before native's hit (file index ``prims`` at ``t_hit``
    on native's primary ray), nudged into that primitive; ``force``: None, or (L, K) the
    shadow of each light at that hit (native's answers); ``mirrored``: None, or (bounces,
    hits_at), whose chains of reflected rays are native's; ``force1``: None, or (use (K,),
    answers (L, K)) at bounce 1's hit; ``force_deep``: None, or the same at bounces 2..D
    ((K, D - 1), (L, K, D - 1))."""
    if len(pixels) == 1:  # (a kernel 1 wide reads its inputs as constants: another kernel)
        pixels, prims, t_hit = (np.repeat(x, 2) for x in (pixels, prims, t_hit))
        force = None if force is None else np.repeat(force, 2, axis=1)
        force1 = None if force1 is None else (np.repeat(force1[0], 2),
                                              np.repeat(force1[1], 2, axis=1))
        force_deep = None if force_deep is None else (np.repeat(force_deep[0], 2, axis=0),
                                                      np.repeat(force_deep[1], 2, axis=1))
    chain = _native_chain(integrator, pixels, prims, t_hit, mirrored)
    # (where float32 still met another primitive than native's at some bounce, a second pass
    # forces native's hits)
    trace = functools.partial(_traced, integrator, scene, pixels, force, mirrored, force1,
                              force_deep, chain)
    colour, landed = trace()
    if not landed.all():
        again, _ = trace(_native_hits(integrator, scene, chain))
        colour[~landed] = again[~landed]
    write_pixels(image, pixels, colour)


def _native_chain(integrator, pixels, prims, t_hit, mirrored):
    """Native's hits along the re-traced rays, per bounce 0 (the primary hit) .. D: (has a
    ray, where the ray cast starts (the scene's coordinates), its direction, the hit's file
    index (-1 a miss), native's t on it from the ray's origin in the file's coordinates, that
    origin); bounces 1..D only where ``mirrored``."""
    geometry = integrator.watertight
    o, d = native_rays(geometry.camera, pixels)
    out = [(np.ones(len(pixels), dtype=bool), deep_bounces.nudged(geometry, o, d, prims, t_hit),
            d, prims, t_hit, o)]
    if mirrored is not None:
        bounces, hits_at = mirrored
        for has, origin, r, h, t in bounces.chain(geometry, pixels, hits_at(pixels),
                                                  bounces.depth):
            hit = has & (h >= 0)
            start = origin - geometry.shift
            start[hit] = deep_bounces.nudged(geometry, origin[hit], r[hit], h[hit], t[hit])
            out.append((has, start, r, np.where(has, h, -1), t, origin))
    return out


def _traced(integrator, scene, pixels, force, mirrored, force1, force_deep, chain, hits=None):
    """The render's trace kernel on the rays of ``chain`` (_native_chain's) with refine's
    answers forced (see retrace; ``hits``: forced_hits's, None: float32's own): (colour (K, 3),
    whether float32 met native's hit at every bounce)."""
    geometry, t = integrator.watertight, integrator.t
    _, start, d, _, _, _ = chain[0]
    integrator.retracing = integrator.retrace_flag(len(pixels), True)
    integrator.force_shadows = integrator.forced_shadows(len(pixels), force, force1,
                                                         force_deep)
    integrator.force_hit = None if hits is None else integrator.forced_hits(scene, hits)
    integrator.force_surface = integrator.forced_surfaces(
        len(pixels), _native_surfaces(geometry, chain, integrator._depth() + 1))
    if mirrored is not None:
        # (every re-traced chain is native's: from a moved start float32 would find its own)
        has, fo, fd, native = (np.stack(x, axis=1) for x in list(zip(*chain[1:]))[:4])
        integrator.force_reflection = integrator.forced_reflections(
            len(pixels), (has, fo, fd, has & (native < 0)))
    # The render's trace kernel again: the same inputs, and the same records, into a scratch
    # copy of bounces 2..D's (the re-trace keeps none).
    deep, deep_words = t.deep, t.deep_words
    depth = integrator._depth()
    if deep is not None:
        entries = len(pixels) * (depth - 1)
        t.deep = dr.full(mi.UInt32, NONE, entries)
        if deep_words is not None:
            t.deep_words = [dr.zeros(mi.UInt32, entries) for _ in deep_words]
    try:
        colour = mi.Color3f(integrator.trace(scene, *kernel_inputs(vectors(t.Point, start),
                                                                   vectors(t.Vector, d))))
        # (raveled as the render's: the same kernel)
        colour = dr.ravel(colour)
        retraced = packed_hits(integrator)
        kernel_outputs(colour, *retraced.arrays())
        found = [retraced.prims, retraced.reflected]
        if retraced.deep is not None:
            found += list(np.asarray(retraced.deep).reshape(len(pixels), depth - 1).T)
    finally:
        integrator.force_shadows = integrator.force_reflection = integrator.retracing = None
        integrator.force_hit = integrator.force_surface = None
        t.deep, t.deep_words = deep, deep_words
    tables = geometry.tables
    landed = np.ones(len(pixels), dtype=bool)
    for (has, _, _, native, _, _), ids in zip(chain, found):
        if ids is not None:
            file = tables.file_np[np.minimum(np.asarray(ids), tables.count)]
            landed &= ~has | (native < 0) | (file == native)
    return np.asarray(colour).reshape(-1, 3), landed


def _native_surfaces(geometry, chain, entries):
    """Native's hits along the re-traced rays (``chain``: _native_chain's) per ray and bounce
    0..``entries`` - 1: (whether a hit, its point (the scene's coordinates), its normal)."""
    rays = len(chain[0][0])
    use = np.zeros((rays, entries), dtype=bool)
    p, n = np.zeros((rays, entries, 3)), np.zeros((rays, entries, 3))
    for k, (has, _, r, native, t, origin) in enumerate(chain):
        hit = np.flatnonzero(has & (native >= 0))
        kind, a, b, c = geometry.prims(native[hit])
        at = origin[hit] + r[hit] * t[hit, None]
        use[hit, k], p[hit, k], n[hit, k] = True, at - geometry.shift, \
            native_normals(kind, a, b, c, at)
    return use, p, n


def _native_hits(integrator, scene, chain):
    """forced_hits's ``hits`` for the re-traced rays (``chain``: _native_chain's), per ray
    and bounce 0..D: whether to force it, the shape's index in scene.shapes(), the primitive
    there, t along the ray cast and the normal."""
    geometry = integrator.watertight
    position = {shape.id(): k for k, shape in enumerate(scene.shapes())}
    order = np.array([position[name] for name in geometry.by_shape], dtype=np.int64)
    use, p, n = _native_surfaces(geometry, chain, integrator._depth() + 1)
    shape, local = (np.zeros(use.shape, dtype=np.int64) for _ in range(2))
    t_cast = np.zeros(use.shape)
    for k, (has, cast_from, r, native, _, _) in enumerate(chain):
        hit = np.flatnonzero(use[:, k])
        number, local[hit, k] = geometry.shape_prims(native[hit])
        shape[hit, k] = order[number]
        t_cast[hit, k] = _dot(p[hit, k] - cast_from[hit], r[hit])
    return use, shape, local, t_cast, n


def write_pixels(image, pixels, rgb):
    """image (mi.TensorXf, H x W x 3)[pixels] = rgb ((N, 3) numpy)."""
    at = (pixels[:, None] * 3 + np.arange(3)).ravel().astype(np.uint32)
    dr.scatter(image.array, mi.Float(rgb.astype(np.float32).ravel()), mi.UInt32(at))
