"""Is this scene inside the range where float32 (llvm_ad_rgb, scalar_rgb) renders it exactly?

ceng2mi moves the scene so the camera sits at the origin (in double precision) before Mitsuba
rounds it to float32, so the distance of the whole scene from the origin does not matter; what
does is the size of the scene seen from the camera against the shadow epsilon. Shadow and
mirror rays start ``epsilon`` away from the hit point; float32 places a hit point R away from
the camera only to within a few units of R * 2^-24, and once the epsilon is not well above
that, a shadow ray can hit its own surface where the double-precision tracer's does not
(shadow acne, a mirror seeing itself).

The threshold is measured, not derived: ``ceng2mi bench --stability`` (docs/bench.md) sweeps
the epsilon and finds where llvm_ad_rgb first has more than 0.01 % of the pixels off by more
than 1. Everything else it sweeps (scale, distance from the origin, recursion depth up to 50,
view angles down to 0.001 degree, triangles down to 1e-7 wide) stayed exact and needs no check.
"""

import numpy as np

# Smallest shadow epsilon that stayed exact, per unit of distance from the camera, measured by
# the epsilon sweep (docs/bench.md): exact from 1.8e-6 * R, broken at 1e-6 * R. The check asks
# for a little margin above the measured edge.
EPSILON_PER_DISTANCE = 2e-6


def scene_radius(scene):
    """The largest distance from the camera of anything a ray can hit or a shadow ray aim at:
    the vertices of triangles and meshes, sphere surfaces, point lights."""
    eye = np.asarray(scene.camera.position, dtype=np.float64)
    verts = np.asarray(scene.vertices, dtype=np.float64).reshape(-1, 3)
    used = [np.asarray(t.vertices, dtype=np.int64) for t in scene.triangles]
    used += [np.asarray(m.faces, dtype=np.int64).ravel() for m in scene.meshes]
    radius = 0.0
    if used and len(verts):
        # A mask, not np.unique: O(N) instead of a sort of every face index (1M-face meshes).
        mask = np.zeros(len(verts), dtype=bool)
        for u in used:
            mask[u - 1] = True
        radius = float(np.max(np.linalg.norm(verts[mask] - eye, axis=1)))
    for s in scene.spheres:
        centre = verts[s.center - 1]
        radius = max(radius, float(np.linalg.norm(centre - eye)) + float(s.radius))
    for light in scene.lights:
        radius = max(radius, float(np.linalg.norm(np.asarray(light.position) - eye)))
    return radius


def _uses_epsilon(scene):
    """Shadow rays (any light) or mirror rays (a mirror and a depth above 0) start at p + eps."""
    if scene.face_count == 0 and not scene.spheres:
        return False
    mirrors = scene.max_depth > 0 and any(m.mirrors for m in scene.materials.values())
    return bool(scene.lights) or mirrors


def check_float32_range(scene):
    """Warnings (``warning: ...``, without the file name) for a scene float32 may not render
    exactly; an empty list when it is inside the measured range."""
    if not _uses_epsilon(scene):
        return []
    radius = scene_radius(scene)
    need = EPSILON_PER_DISTANCE * radius
    eps = float(scene.shadow_epsilon)
    if eps >= need:
        return []
    return [f"warning: #ShadowRayEpsilon {eps:g} is below what float32 resolves "
            f"{radius:.3g} from the camera ({EPSILON_PER_DISTANCE:g} x that = {need:.2g}): "
            f"llvm_ad_rgb may show shadow acne the double-precision tracer does not; for an "
            f"exact image use ./Raytracer (double precision) or an epsilon of at least "
            f"{need:.2g} (scalar_rgb is float32 too)"]
