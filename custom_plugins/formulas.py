"""The constants and formulas the integrator, the edge decisions' kernels (near_edges, tables)
and their host twins (host_tests, watertight) share: each in one home.

The formulas are written once over the operations they need (``dot``, ``sqrt``, ``maximum``),
so that the same lines run on Dr.Jit arrays in the kernels and on numpy arrays on the host
(``test_plugins.test_shared_formulas_agree_on_both_sides`` checks the two).
"""

NONE = 0xFFFFFFFF  # no primitive (a file index) or no say; a recorded id: no ray cast
MISS = 0xFFFFFFFE  # a recorded id: the ray hit nothing
# refine's shadow record: per LIGHTS_PER_WORD lights one UInt32 word, bit k blocked, bit
# LIGHTS_PER_WORD + k whether the light matters
LIGHTS_PER_WORD = 16
BLOCKED_BITS = (1 << LIGHTS_PER_WORD) - 1
# watertight.refine decides a pixel's shadow ray again only where its light adds at least this
# much (0..255 scale): a smaller term, lit or not, moves the 8-bit value by at most 1 level.
SHADOW_MATTERS = 0.5
# ... and wherever p lies within this share of its coordinates of the light: at native's point
# on the light the term is 0/0, NaN, which shows only at native's own point (the re-trace's).
AT_LIGHT = 2.0 ** -20


def light_matters(largest_term, dist, largest_p):
    """Whether refine decides a shadow ray again (SHADOW_MATTERS, AT_LIGHT), from the term's
    largest channel, the distance to the light and p's largest coordinate."""
    return (largest_term >= SHADOW_MATTERS) | (dist <= AT_LIGHT * (largest_p + 1.0))

# Precise mode (integrator._offset): how far a ray origin must be off the surface for float32 to
# see it on the right side, in float32 roundings (2^-24) of the hit point's size (the origin's own
# rounding and Embree's arithmetic around it) and of the hit primitive's largest coordinate
# (the float32 copy of the primitive: each rounded vertex coordinate moves by at most 2^-24 of
# it, the rounded plane along its normal by at most sqrt(3) of that, hence 2). Measured on the
# huge-triangles sweep (128x128, epsilon 1e-3, pass: <= 0.01 % of the pixels off by > 1):
# 0 primitive roundings (|p| alone) passed up to H = 1e4, 0.5 to 4 up to 5.6e4, 16 up to 3.2e4;
# the fewer, the fewer pixels off at all (more than the rounding skips occluders next to the
# surface that the double-precision tracer sees: at H = 1e6, 0.03 % off with 0.5, 0.06 % with
# 2, 5.9 % with 16). 2 is the smallest count the rounding bound covers. Grazing directions
# count as MIN_OFFSET_COSINE at least (so the offset stays bounded).
OFFSET_ULPS = 16.0
PRIMITIVE_ULPS = 2.0
MIN_OFFSET_COSINE = 0.02
FLOAT32_ROUNDING = 2.0 ** -24
# native/bvh.h's bound on the rounding of a sheared edge function, per unit of its terms' sizes
EDGE_ROUNDING = 2e-15
# A shadow ray starts eps off its own surface; below this many double roundings (2^-52) of the
# scene's size native's test of that surface itself is decided by rounding (at eps = 0, acne),
# and watertight.refine decides every lit pixel's shadow rays (the host's own 1e6 band).
SELF_TEST_ROUNDINGS = 1e6
DOUBLE_ROUNDING = 2.0 ** -52


def self_test_unsure(epsilon, size):
    """Whether a shadow ray leaving a surface of a scene whose coordinates reach ``size`` is
    so close to it (``epsilon``) that native's test of that surface is decided by rounding."""
    return epsilon <= SELF_TEST_ROUNDINGS * DOUBLE_ROUNDING * size


def ray_offset(maximum, epsilon, largest_p, scale, abs_cosine):
    """The epsilon a ray leaving a surface starts at (integrator._offset has the why): the
    shadow epsilon, or more where it is within a few float32 roundings of |p| (``largest_p``)
    or of the hit primitive's size (``scale``) along the ray (``abs_cosine``: |n.direction|)."""
    size = maximum(OFFSET_ULPS * largest_p, PRIMITIVE_ULPS * scale)
    cosine = maximum(abs_cosine, MIN_OFFSET_COSINE)
    return maximum(epsilon, FLOAT32_ROUNDING * size / cosine)


def sphere_roots(dot, sqrt, maximum, o, d, centre, radius):
    """native/bvh.h's sphere quadratic for o + t*d: (t1, t2, discriminant, sqrt of it, qa,
    qb): the roots are (-qb -+ sqrt(qb^2 - qa qc)) / qa (no root where the discriminant is
    negative); native takes t1 if positive, else t2."""
    oc = o - centre
    qa, qb = dot(d, d), dot(d, oc)
    qc = dot(oc, oc) - radius * radius
    disc = qb * qb - qa * qc
    sq = sqrt(maximum(disc, 0.0))
    return (-qb - sq) / qa, (-qb + sq) / qa, disc, sq, qa, qb


def sheared(az, ax, ay, sx, sy, absolute):
    """One vertex in native's shear frame (a vertex minus the ray origin, components along the
    ray's dominant axis kz and the other two): (x, y, and their terms' sizes for the bound)."""
    mx, my = sx * az, sy * az
    return ax - mx, ay - my, absolute(ax) + absolute(mx), absolute(ay) + absolute(my)


def edge_function(p, q):
    """The sheared edge function of the edge p -> q (sheared vertices) and the size of its
    terms: (e, size); native's bound on its rounding is EDGE_ROUNDING * size, and |e| above
    the bound is its exact sign."""
    return q[0] * p[1] - q[1] * p[0], q[2] * p[3] + q[3] * p[2]


EDGES = ((0, 1), (1, 2), (2, 0))


def beside(dot, maximum, p, a, b, c):
    """Whether ``p``, a point in triangle abc's plane, lies within twice the triangle's reach
    from its centroid: where a ray crossing that plane outside the triangle may meet one across
    its edges (a sliver, edge_passes.NearestRays and host_tests._passed_in_front)."""
    m = (a + b + c) / 3
    reach = maximum(dot(a - m, a - m), maximum(dot(b - m, b - m), dot(c - m, c - m)))
    return dot(p - m, p - m) <= 4 * reach
