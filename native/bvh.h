// A binned-SAH bounding volume hierarchy over the scene's triangles and spheres together.
//
// Layout: each node is one 64-byte cache line holding the boxes of its two children (so both
// are tested at once, two doubles per SSE2 register), in depth-first order. Boxes are floats
// padded outward, so a box can only be too big, never too small: the BVH changes which
// primitives are tested, never the result. The primitives themselves are permuted in place
// into leaf order, so a leaf reads one contiguous run.
#pragma once
#include <cstdint>
#include <vector>

#include "scene.h"

struct alignas(64) BvhNode {
    float lo[3][2], hi[3][2];  // [axis][child]
    uint32_t child[2];         // an inner child: its node index; a leaf: its first primitive
    uint32_t count[2];         // kLeaf | number of primitives for a leaf, 0 for an inner child
};
constexpr uint32_t kLeaf = 0x80000000u;

struct Hit {
    double t;
    uint32_t prim;  // index into the (permuted) primitive arrays
};

class Bvh {
  public:
    // Takes the scene's primitives (permuting them into leaf order).
    explicit Bvh(Scene& scene);

    // Nearest hit with t > 0. Equally near hits go to the primitive first in the file, so the
    // answer does not depend on the tree. Returns false when nothing is hit.
    bool closest(const Vec3& o, const Vec3& d, Hit& hit) const;

    // Whether anything is hit at 0 < t < tmax (shadow rays: stops at the first one).
    bool any(const Vec3& o, const Vec3& d, double tmax) const;

    size_t node_count() const { return nodes_.size(); }

  private:
    const std::vector<PrimGeom>& prims_;
    const std::vector<uint32_t>& meta_;
    std::vector<uint32_t> file_index_;  // permuted position -> file order
    std::vector<BvhNode> nodes_;
};

// The intersection tests of RULES.md, exactly; shared by the BVH and nothing else.
// Triangle: Moller-Trumbore, inclusive bounds, only an exactly parallel ray is rejected.
inline double intersect_triangle(const PrimGeom& g, const Vec3& o, const Vec3& d) {
    const Vec3 pvec = cross(d, g.c);
    const double det = dot(g.b, pvec);
    if (det == 0) return -1;
    const Vec3 tvec = o - g.a;
    const double u_num = dot(tvec, pvec);
    // u = u_num / det < 0 exactly when the signs differ: most misses need no division.
    if (det > 0 ? u_num < 0 : u_num > 0) return -1;
    const double u = u_num / det;
    if (!(u >= 0 && u <= 1)) return -1;  // written so that NaN misses
    const Vec3 qvec = cross(tvec, g.b);
    const double v_num = dot(d, qvec);
    if (det > 0 ? v_num < 0 : v_num > 0) return -1;
    const double v = v_num / det;
    if (!(v >= 0 && u + v <= 1)) return -1;
    return dot(g.c, qvec) / det;
}

// Sphere: the smallest positive root (or -1).
inline double intersect_sphere(const PrimGeom& g, const Vec3& o, const Vec3& d) {
    const double r = g.b.x;
    const Vec3 oc = o - g.a;
    const double a = dot(d, d);
    const double b = dot(d, oc);
    const double c = dot(oc, oc) - r * r;
    const double disc = b * b - a * c;
    if (!(disc >= 0)) return -1;
    const double sq = std::sqrt(disc);
    const double t1 = (-b - sq) / a;
    if (t1 > 0) return t1;
    return (-b + sq) / a;
}
