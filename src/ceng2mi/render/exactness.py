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


# A point light on a surface (within this many float32 roundings of it, as the plugins'
# LightSurfaces.at_lights finds them): float32's hit points beside it lie a rounding off the
# surface, and n.l, tiny there, comes out as that rounding over a distance that is tiny too,
# times the light's I/d^2. Random scenes with such a light (bench --unseen, seeds 132, 199, 236,
# 278) were off by up to 121 levels in float32 and agree in precise mode (docs/render.md).
LIGHT_ON_SURFACE_ROUNDINGS = 64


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
    if not precise and scene.lights:
        on = lights_on_surfaces(scene)
        if on:
            warnings.append(
                f"warning: point light {', '.join(map(str, on))} lies on a surface: float32 "
                f"shades the points beside it from hit points a rounding off that surface, and "
                f"may differ from the double-precision tracer around the light; llvm_ad_rgb's "
                f"precise mode (which --precise auto picks here) is exact")
    return warnings + ([] if epsilon_decided else _epsilon_warnings(scene, precise))


def lights_on_surfaces(scene):
    """The ids of the point lights that lie on a triangle or a sphere (within
    LIGHT_ON_SURFACE_ROUNDINGS float32 roundings of its largest coordinate, the camera at the
    origin)."""
    eye = np.asarray(scene.camera.position, dtype=np.float64)
    verts = np.asarray(scene.vertices, dtype=np.float64).reshape(-1, 3)
    rounding = LIGHT_ON_SURFACE_ROUNDINGS * 2.0 ** -24
    lights = [np.asarray(light.position, dtype=np.float64) for light in scene.lights]
    on = [any(abs(np.linalg.norm(at - verts[s.center - 1]) - s.radius)
              <= rounding * max(np.abs(at - eye).max(),
                                np.abs(verts[s.center - 1] - eye).max() + s.radius)
              for s in scene.spheres) for at in lights]
    faces = [np.asarray(t.vertices, dtype=np.int64).reshape(1, 3) for t in scene.triangles]
    faces = ([np.concatenate(faces)] if faces else []) + [m.faces for m in scene.meshes]
    if faces and len(verts):
        # (the vertices' cube first, from a flat min/max: per axis, strided, took 40 ms on 1M)
        lo, hi = verts.min(), verts.max()
        farthest = np.stack([lo - eye, hi - eye] + [at - eye for at in lights])
        reach = rounding * np.abs(farthest).max()
        inside = [k for k, at in enumerate(lights)
                  if not on[k] and np.all(at >= lo - reach) and np.all(at <= hi + reach)]
        columns = [np.ascontiguousarray(verts[:, axis]) for axis in range(3)] if inside else []
        for k in inside:
            near = [f[_boxes_around(lights[k], columns, f, reach)] - 1 for f in faces]
            on[k] = any(_on_a_triangle(lights[k] - eye, verts[f] - eye, rounding)
                        for f in near if len(f))
    return [light.id for light, found in zip(scene.lights, on) if found]


def _boxes_around(at, columns, faces, reach):
    """Which ``faces`` (1-based vertex indices) have a box that holds the point ``at``, widened
    by ``reach``: per vertex and axis (``columns``), whether it lies at or below ``at`` and at
    or above it (6 bits), and per face the bits of its 3 vertices together (1-byte gathers)."""
    bits = np.zeros(len(columns[0]) + 1, dtype=np.uint8)  # (bits[0]: no vertex, for 1-based)
    for axis, column in enumerate(columns):
        bits[1:] |= (column <= at[axis] + reach).view(np.uint8) << (2 * axis)
        bits[1:] |= (column >= at[axis] - reach).view(np.uint8) << (2 * axis + 1)
    around = bits[faces]
    return (around[:, 0] | around[:, 1] | around[:, 2]) == 0b111111


def _on_a_triangle(at, corners, rounding):
    """Whether the point ``at`` lies within rounding x the largest coordinate of one of the
    triangles' planes (``corners``: (F, 3, 3)) and inside its box widened as much (the camera
    at the origin)."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    lo, hi = np.minimum(np.minimum(a, b), c), np.maximum(np.maximum(a, b), c)
    reach = rounding * np.maximum(np.maximum(np.abs(lo), np.abs(hi)).max(axis=1),
                                  np.abs(at).max())
    n = np.cross(b - a, c - a)
    plane = np.abs(((at - a) * n).sum(axis=1)) <= reach * np.linalg.norm(n, axis=1)
    box = np.all((at >= lo - reach[:, None]) & (at <= hi + reach[:, None]), axis=1)
    return bool(np.any(plane & box))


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
