// A binned-SAH bounding volume hierarchy over the scene's triangles and spheres together.
//
// Layout: each node is one 64-byte cache line holding the boxes of its two children (so both
// are tested at once, two doubles per SSE2 register), in depth-first order. Boxes are floats
// padded outward, so a box can only be too big, never too small: the BVH changes which
// primitives are tested, never the result. The primitives themselves are permuted in place
// into leaf order, so a leaf reads one contiguous run.
#pragma once
#include <cmath>
#include <cstdint>
#include <limits>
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
    double vertex_max() const { return vmax_; }

  private:
    const std::vector<PrimGeom>& prims_;
    const std::vector<uint32_t>& meta_;
    std::vector<uint32_t> file_index_;  // permuted position -> file order
    std::vector<BvhNode> nodes_;
    double vmax_ = 0;  // the largest |coordinate| of any triangle vertex (TriRay's bound)
};

// The intersection tests of RULES.md, exactly; shared by the BVH and nothing else.
//
// Triangle: watertight (Woop, Benthin, Wald, JCGT 2013) with exact edge decisions. The ray
// is sheared so that it becomes the +z axis (permuting x, y, z by its largest component);
// the vertices are projected, and each edge function is the 2D cross product of two projected
// vertices. A shared edge's two triangles compute it from the same two projected vertices, but
// rounding can still put the ray on the wrong side of an edge it passes within ~1e-16 of, so
// a sign is only taken from double where the value is above its rounding bound; below that it
// is the exact sign of D.((P-O)x(Q-O)) (expansion arithmetic, bvh.cpp), which the sheared
// edge function equals in sign (the swap of kx/ky for a negative kz keeps the winding). So the
// hit/miss decision is the exact one for the double ray: a ray through a shared edge or
// vertex hits every triangle that touches it (inclusive bounds), never none.
// t is Moller-Trumbore's (unchanged from before the watertight test): only det == 0 (an
// exactly parallel ray in double) is rejected.
struct TriRay {
    Vec3 o, d;
    int kx = 0, ky = 1, kz = 2;
    double sx = 0, sy = 0;
    double ox = 0, oy = 0, oz = 0;  // o[kx], o[ky], o[kz]
    double bound = 0;  // |edge function| above this: its double sign is exact
    bool valid = true;  // false: no direction (NaN or 0), the ray hits no triangle
    // vmax: the scene's largest vertex coordinate magnitude (bounds |vertex - o|).
    TriRay(const Vec3& o_, const Vec3& d_, double vmax);
};

// The exact sign (-1, 0, 1) of D.((P-O)x(Q-O)) (bvh.cpp).
int exact_edge_sign(const Vec3& p, const Vec3& q, const Vec3& o, const Vec3& d);

namespace watertight {
inline const real* xyz(const Vec3& v) { return &v.x; }  // Vec3 is three reals in a row

// A vertex relative to the ray origin, sheared: x = a_kx - sx a_kz, y = a_ky - sy a_kz.
struct Projected {
    double x, y;
};
inline Projected project(const Vec3& v, const TriRay& r) {
    const real* p = xyz(v);
    const double az = p[r.kz] - r.oz;
    return {(p[r.kx] - r.ox) - r.sx * az, (p[r.ky] - r.oy) - r.sy * az};
}

// The sign of the edge function e = q.x * p.y - q.y * p.x (edge from vertex vp to vq), exact:
// from double where |e| is above the ray's bound, else resolve_sign (bvh.cpp): a tighter
// bound of this edge, then exact arithmetic on the vertices.
int resolve_sign(double e, const Vec3& vp, const Vec3& vq, const TriRay& r);
inline int edge_sign(double e, const Vec3& vp, const Vec3& vq, const TriRay& r) {
    if (e > r.bound) return 1;
    if (e < -r.bound) return -1;
    return resolve_sign(e, vp, vq, r);
}
}  // namespace watertight

// The value a test returns for a miss (hits-behind-origin: any t is a hit, so NaN).
#ifdef MISTAKE_HITS_BEHIND_ORIGIN
constexpr double kMiss = std::numeric_limits<double>::quiet_NaN();
#else
constexpr double kMiss = -1;
#endif

#ifdef MISTAKE_NOT_WATERTIGHT
// The plain Moller-Trumbore test, rejecting small determinants: rounding lets a ray through
// an edge shared by two triangles miss both (the cracks of RULES.md's floor grid).
inline double intersect_triangle(const PrimGeom& g, const TriRay& r) {
    const Vec3 e1 = g.b - g.a, e2 = g.c - g.a;
    const Vec3 pvec = cross(r.d, e2);
    const double det = dot(e1, pvec);
#ifdef MISTAKE_BACKFACE_CULLING
    if (det < 1e-9) return kMiss;
#else
    if (std::fabs(det) < 1e-9) return kMiss;
#endif
    const Vec3 tvec = r.o - g.a;
    const double u = dot(tvec, pvec) / det;
    if (!(u >= 0 && u <= 1)) return kMiss;
    const Vec3 qvec = cross(tvec, e1);
    const double v = dot(r.d, qvec) / det;
    if (!(v >= 0 && u + v <= 1)) return kMiss;
    return dot(e2, qvec) / det;
}
#else
inline double intersect_triangle(const PrimGeom& g, const TriRay& r) {
    using namespace watertight;
    const Projected A = project(g.a, r), B = project(g.b, r);
    const int sw = edge_sign(B.x * A.y - B.y * A.x, g.a, g.b, r);  // edge a -> b
    const Projected C = project(g.c, r);
    const int su = edge_sign(C.x * B.y - C.y * B.x, g.b, g.c, r);  // edge b -> c
    if (sw * su < 0) return kMiss;
    const int sv = edge_sign(A.x * C.y - A.y * C.x, g.c, g.a, r);  // edge c -> a
    if (sv * su < 0 || sv * sw < 0) return kMiss;
    if (su == 0 && sv == 0 && sw == 0) return kMiss;  // the ray lies in the triangle's plane
    // t by Moller-Trumbore on the file-order vertices.
    const Vec3 e1 = g.b - g.a, e2 = g.c - g.a;
    const double det = dot(e1, cross(r.d, e2));
#ifdef MISTAKE_BACKFACE_CULLING  // only the front face is hit (det > 0: the ray meets n = e1 x e2 head-on)
    if (!(det > 0)) return kMiss;
#else
    if (det == 0) return kMiss;
#endif
    const Vec3 qvec = cross(r.o - g.a, e1);
    return dot(e2, qvec) / det;
}
#endif

// Sphere: the smallest positive root (or kMiss).
inline double intersect_sphere(const PrimGeom& g, const Vec3& o, const Vec3& d) {
    const double r = g.b.x;
    const Vec3 oc = o - g.a;
    const double a = dot(d, d);
    const double b = dot(d, oc);
    const double c = dot(oc, oc) - r * r;
    const double disc = b * b - a * c;
    if (!(disc >= 0)) return kMiss;
    const double sq = std::sqrt(disc);
    const double t1 = (-b - sq) / a;
#ifdef MISTAKE_HITS_BEHIND_ORIGIN  // the smaller root, whatever its sign
    return t1;
#endif
    if (t1 > 0) return t1;
    return (-b + sq) / a;
}
