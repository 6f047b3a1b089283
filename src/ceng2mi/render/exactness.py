"""Is this scene inside the range where float32 (llvm_ad_rgb, scalar_rgb) renders it exactly?

ceng2mi moves the scene so the camera sits at the origin (in double precision) before Mitsuba
rounds it to float32, so the distance of the whole scene from the origin does not matter; what
does is the size of the scene seen from the camera against the shadow epsilon. Shadow and
mirror rays start ``epsilon`` away from the hit point; float32 places a hit point R away from
the camera only to within a few units of R * 2^-24, and once the epsilon is not well above
that, a shadow ray can hit its own surface where the double-precision tracer's does not
(shadow acne, a mirror seeing itself).

The thresholds are measured, not derived: ``ceng2mi bench --stability`` (docs/bench.md) sweeps
the epsilon and finds where llvm_ad_rgb on float32 alone first has more than 0.01 % of the
pixels off by more than 1, the size of huge triangles for precise mode, and how small a pixel
may be seen from the camera (tiny triangles through a telephoto view). Everything else it
sweeps (scale, distance from the origin, recursion depth up to 50, view angles down to 0.001
degree, tiny triangles seen from nearby) stayed exact and needs no check.
"""

import numpy as np

# Smallest shadow epsilon that stayed exact, per unit of distance from the camera, measured by
# the epsilon sweep (docs/bench.md): exact from 1.8e-6 * R, broken at 1e-6 * R. The check asks
# for a little margin above the measured edge.
EPSILON_PER_DISTANCE = 2e-6
# Precise mode (double-precision hit points, render.wants_precise) lowers that edge (the
# epsilon sweep stayed exact down to 1e-9 * R), but its shadow rays still meet the float32 copy
# of the triangles, whose vertices R from the camera are rounded by up to R * 2^-24. The
# huge-triangles sweep measured it (R the farthest triangle vertex): exact with an epsilon of
# 1.3e-8 * R, broken at 7.1e-9 * R, since the integrator's offset counts the hit triangle's
# largest coordinate (before: 7.1e-8 and 4.0e-8). The check still asks for about one float32
# step of R: below it the float32 copy of ANY triangle near a hit (an occluder, not only the
# hit one) may be off by more than the epsilon, which that sweep (small occluders on a huge
# floor) does not test; about 8x conservative there, more for compact scenes.
PRECISE_EPSILON_PER_DISTANCE = 1e-7


# A pixel seen from the camera must span enough float32 steps for edges to land on the same
# pixels as in double precision: a telephoto view of a small scene breaks that whatever the
# epsilon. The tiny-triangles sweep (seen from afar) measured it: exact with pixels of 105
# float32 steps (1.26e-5 rad), broken at 33. The check asks for 100 steps.
PIXEL_ANGLE_MIN = 100 * 2.0 ** -24 * 2  # 100 float32 steps of 1 (2^-23 each): 1.19e-5 rad


def pixel_angle(scene):
    """The angle one pixel spans (radians, the smaller side): near-plane size over pixels over
    the near distance."""
    c = scene.camera
    left, right, bottom, top = c.near_plane
    return min(abs(right - left) / c.width, abs(top - bottom) / c.height) / c.near_distance


def scene_radius(scene, triangles_only=False):
    """The largest distance from the camera of anything a ray can hit or a shadow ray aim at:
    the vertices of triangles and meshes, sphere surfaces, point lights (``triangles_only``:
    the vertices alone, the geometry precise mode still meets in float32)."""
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
    if triangles_only:
        return radius
    return max(radius, _spheres_and_lights_radius(scene, verts, eye))


def _spheres_and_lights_radius(scene, verts, eye):
    """The farthest sphere surface or light from the eye (0 when there are none)."""
    radius = 0.0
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


def check_float32_range(scene, precise=False, epsilon_decided=False):
    """Warnings (``warning: ...``, without the file name) for a scene float32 may not render
    exactly; an empty list when it is inside the measured range. ``precise``: the render uses
    precise mode (its own, lower threshold); ``epsilon_decided``: the edge decisions decided
    every ray leaving a surface as native does (its epsilon is within double rounding:
    RenderResult.epsilon_decided), so the epsilon has no warning."""
    warnings = []
    angle = pixel_angle(scene)
    if (scene.face_count or scene.spheres) and angle < PIXEL_ANGLE_MIN:
        warnings.append(
            f"warning: a pixel spans {angle:.2g} rad, under 100 float32 steps "
            f"({PIXEL_ANGLE_MIN:.2g}): float32 cannot place edges to the pixel in so narrow a "
            f"view, llvm_ad_rgb may differ from the double-precision tracer along edges; for an "
            f"exact image use ./Raytracer (double precision)")
    return warnings + ([] if epsilon_decided else _epsilon_warnings(scene, precise))


def radius_bound(scene, triangles_only=False):
    """An upper bound of ``scene_radius``: the farthest corner of the cube [lo, hi]^3, lo and hi
    the smallest and largest coordinate of any vertex (used or not), instead of the farthest
    used vertex. A min/max over the flat vertex list is ~1 ms on a 1M-triangle mesh (per axis:
    10 ms, strided); the exact radius (a mask of the used vertices and the distance of each)
    took 25-65 ms there, most of it in fresh memory. Non-finite vertices give inf/NaN, which no
    epsilon passes (the exact radius decides)."""
    eye = np.asarray(scene.camera.position, dtype=np.float64)
    verts = np.asarray(scene.vertices, dtype=np.float64).reshape(-1, 3)
    radius = 0.0
    if (scene.triangles or scene.meshes) and len(verts):
        flat = verts.reshape(-1)
        far = np.maximum(np.abs(flat.min() - eye), np.abs(flat.max() - eye))
        radius = float(np.linalg.norm(far))
    if triangles_only:
        return radius
    return max(radius, _spheres_and_lights_radius(scene, verts, eye))


def _epsilon_warnings(scene, precise):
    if not _uses_epsilon(scene):
        return []
    per_distance = PRECISE_EPSILON_PER_DISTANCE if precise else EPSILON_PER_DISTANCE
    eps = float(scene.shadow_epsilon)
    # The bound is >= the radius: passing it passes the exact check, so only a scene near or
    # below the threshold pays for the exact radius (the same warnings either way).
    if eps >= per_distance * radius_bound(scene, triangles_only=precise):
        return []
    radius = scene_radius(scene, triangles_only=precise)
    need = per_distance * radius
    if eps >= need:
        return []
    if precise:
        return [f"warning: #ShadowRayEpsilon {eps:g} is below one float32 step of the scene's "
                f"farthest triangle vertex, {radius:.3g} from the camera ({per_distance:g} x "
                f"that = {need:.2g}): even precise mode may show shadow acne the double-precision "
                f"tracer does not; for an exact image use ./Raytracer (double precision) or an "
                f"epsilon of at least {need:.2g}"]
    return [f"warning: #ShadowRayEpsilon {eps:g} is below what float32 resolves "
            f"{radius:.3g} from the camera ({per_distance:g} x that = {need:.2g}): "
            f"llvm_ad_rgb may show shadow acne the double-precision tracer does not; for an "
            f"exact image use ./Raytracer (double precision) or an epsilon of at least "
            f"{need:.2g} (scalar_rgb is float32 too)"]
