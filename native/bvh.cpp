#include "bvh.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <system_error>
#include <thread>

#include <emmintrin.h>  // SSE2: every x86-64

namespace {

constexpr int kBins = 16;
constexpr int kMaxLeaf = 8;
constexpr int kMaxDepth = 60;  // traversal stacks hold 2 entries per level
constexpr double kTraversalCost = 3.0;  // relative to one primitive test (measured: fewer nodes, same speed)
constexpr int kParallelDepth = 3;       // the top levels build their halves on 2 threads: 8 tasks
constexpr uint32_t kParallelMin = 50000;

// Build-time boxes are SSE registers (lanes x, y, z, and an ignored 4th lane).
struct Box {
    __m128 lo, hi;
    static Box empty() {
        return {_mm_set1_ps(std::numeric_limits<float>::infinity()), _mm_set1_ps(-std::numeric_limits<float>::infinity())};
    }
    void grow(__m128 l, __m128 h) { lo = _mm_min_ps(lo, l), hi = _mm_max_ps(hi, h); }
    void grow(const Box& b) { grow(b.lo, b.hi); }
    float axis_lo(int k) const { alignas(16) float f[4]; _mm_store_ps(f, lo); return f[k]; }
    float axis_hi(int k) const { alignas(16) float f[4]; _mm_store_ps(f, hi); return f[k]; }
    double area() const {
        alignas(16) float l[4], h[4];
        _mm_store_ps(l, lo), _mm_store_ps(h, hi);
        const double x = double(h[0]) - l[0], y = double(h[1]) - l[1], z = double(h[2]) - l[2];
        return x * y + y * z + z * x;
    }
};

// A primitive while the tree is built: its padded box and where it came from (32 bytes; the
// builder partitions this array itself, so every pass reads memory in order).
struct alignas(16) BuildPrim {
    float lo[3];
    uint32_t index;
    float hi[4];
    // Lane 3 of lo holds the index's bits, a denormal as a float (slow): zero it on load.
    __m128 vlo() const { return _mm_and_ps(_mm_load_ps(lo), _mm_castsi128_ps(_mm_setr_epi32(-1, -1, -1, 0))); }
    __m128 vhi() const { return _mm_load_ps(hi); }
};

// The builder's output: a binary tree in depth-first order, one box per node.
struct BinaryNode {
    float lo[3];
    uint32_t offset;  // inner: index of the right child (the left one is this + 1); leaf: first primitive
    float hi[3];
    uint32_t count;   // 0 for an inner node, else the number of primitives of the leaf
};

struct Builder {
    BuildPrim* prims;

    static __m128 centroid(const BuildPrim& p) { return _mm_mul_ps(_mm_add_ps(p.vlo(), p.vhi()), _mm_set1_ps(0.5f)); }

    // The bounds of prims[begin, end) and of their centroids (one pass).
    void measure(uint32_t begin, uint32_t end, Box& bounds, Box& cbounds) const {
        bounds = Box::empty(), cbounds = Box::empty();
        for (uint32_t i = begin; i < end; i++) {
            bounds.grow(prims[i].vlo(), prims[i].vhi());
            const __m128 c = centroid(prims[i]);
            cbounds.grow(c, c);
        }
    }

    void build_root(uint32_t n, std::vector<BinaryNode>& out) const {
        Box bounds, cbounds;
        measure(0, n, bounds, cbounds);
        build(0, n, 0, out, bounds, cbounds);
    }

    // Emits the subtree of prims[begin, end) (whose bounds and centroid bounds are given) into
    // `out` in depth-first order; interior offsets are positions in `out`. The two halves of the
    // top few levels are built on two threads.
    void build(uint32_t begin, uint32_t end, int depth, std::vector<BinaryNode>& out, const Box bounds,
               const Box cbounds) const {
        const uint32_t node = uint32_t(out.size());
        out.push_back(BinaryNode{});
        const __m128 half = _mm_set1_ps(0.5f);
        for (int k = 0; k < 3; k++) out[node].lo[k] = bounds.axis_lo(k), out[node].hi[k] = bounds.axis_hi(k);
        const uint32_t n = end - begin;
        auto make_leaf = [&] { out[node].offset = begin; out[node].count = n; };
        if (n <= 1 || depth >= kMaxDepth) return make_leaf();

        // Binned SAH over the three axes at once.
        // Small nodes (most of them) get fewer bins: the per-node cost then stays in proportion.
        const int bins = int(std::min<uint32_t>(kBins, std::max<uint32_t>(4, n)));
        alignas(16) float scale_f[4] = {0, 0, 0, 0};
        for (int k = 0; k < 3; k++) {
            const float extent = cbounds.axis_hi(k) - cbounds.axis_lo(k);
            scale_f[k] = extent > 0 ? bins / extent : 0;
        }
        const __m128 scale = _mm_load_ps(scale_f), clo = cbounds.lo;
        const __m128 max_bin = _mm_set1_ps(float(bins - 1)), zero = _mm_setzero_ps();
        auto bins_of = [&](const BuildPrim& p) {  // bin of the centroid along x, y, z
            const __m128 c = _mm_mul_ps(_mm_add_ps(p.vlo(), p.vhi()), half);
            const __m128 b = _mm_mul_ps(_mm_sub_ps(c, clo), scale);
            return _mm_cvttps_epi32(_mm_min_ps(_mm_max_ps(b, zero), max_bin));
        };
        Box bin_box[3][kBins];
        uint32_t bin_count[3][kBins] = {};
        for (int k = 0; k < 3; k++)
            for (int b = 0; b < bins; b++) bin_box[k][b] = Box::empty();
        for (uint32_t i = begin; i < end; i++) {
            alignas(16) int32_t b[4];
            _mm_store_si128(reinterpret_cast<__m128i*>(b), bins_of(prims[i]));
            const __m128 l = prims[i].vlo(), h = prims[i].vhi();
            for (int k = 0; k < 3; k++) {
                bin_count[k][b[k]]++;
                bin_box[k][b[k]].grow(l, h);
            }
        }
        double best_cost = std::numeric_limits<double>::infinity();
        int best_axis = -1, best_split = 0;
        for (int k = 0; k < 3; k++) {
            if (scale_f[k] == 0) continue;
            double right_area[kBins];
            uint32_t right_count[kBins];
            Box acc = Box::empty();
            uint32_t cnt = 0;
            for (int b = bins - 1; b > 0; b--) {
                acc.grow(bin_box[k][b]);
                cnt += bin_count[k][b];
                right_area[b] = cnt ? acc.area() : 0;
                right_count[b] = cnt;
            }
            acc = Box::empty();
            cnt = 0;
            for (int b = 0; b < bins - 1; b++) {
                acc.grow(bin_box[k][b]);
                cnt += bin_count[k][b];
                if (cnt == 0 || right_count[b + 1] == 0) continue;
                const double cost = acc.area() * cnt + right_area[b + 1] * right_count[b + 1];
                if (cost < best_cost) best_cost = cost, best_axis = k, best_split = b + 1;
            }
        }
        const double area = bounds.area();
        const double leaf_cost = double(n);
        const double split_cost = area > 0 ? kTraversalCost + best_cost / area : leaf_cost;
        uint32_t mid;
        Box lb, lcb, rb, rcb;  // the children's bounds and centroid bounds
        bool measured = false;
        if (best_axis < 0) {
            // All centroids coincide: split the run in two if it is too long for a leaf.
            if (n <= kMaxLeaf) return make_leaf();
            mid = begin + n / 2;
        } else {
            if (n <= kMaxLeaf && split_cost >= leaf_cost) return make_leaf();
            // Partition in place; the children's centroid bounds come out of the same pass and
            // their bounds out of the bins, so a child never needs a pass of its own to start.
            lcb = Box::empty(), rcb = Box::empty();
            uint32_t i = begin, j = end;
            while (i < j) {
                alignas(16) int32_t b[4];
                _mm_store_si128(reinterpret_cast<__m128i*>(b), bins_of(prims[i]));
                const __m128 c = centroid(prims[i]);
                if (b[best_axis] < best_split) {
                    lcb.grow(c, c);
                    i++;
                } else {
                    rcb.grow(c, c);
                    std::swap(prims[i], prims[--j]);
                }
            }
            mid = i;
            lb = Box::empty(), rb = Box::empty();
            for (int b = 0; b < bins; b++) (b < best_split ? lb : rb).grow(bin_box[best_axis][b]);
            measured = true;
            if (mid == begin || mid == end) mid = begin + n / 2, measured = false;  // cannot happen; be safe
        }
        if (!measured) {
            measure(begin, mid, lb, lcb);
            measure(mid, end, rb, rcb);
        }
        out[node].count = 0;
        std::vector<BinaryNode> right;
        std::thread worker;
        if (depth < kParallelDepth && n > kParallelMin) {
            right.reserve(2 * size_t(end - mid));  // address space only: untouched pages cost nothing
            try {
                worker = std::thread([&] { build(mid, end, depth + 1, right, rb, rcb); });
            } catch (const std::system_error&) {  // no thread to be had: build it here instead
            }
        }
        if (worker.joinable()) {
            build(begin, mid, depth + 1, out, lb, lcb);
            worker.join();
            const uint32_t base = uint32_t(out.size());
            out[node].offset = base;
            for (BinaryNode r : right) {
                if (r.count == 0) r.offset += base;
                out.push_back(r);
            }
        } else {
            build(begin, mid, depth + 1, out, lb, lcb);
            out[node].offset = uint32_t(out.size());
            build(mid, end, depth + 1, out, rb, rcb);
        }
    }
};

// One node to the wide layout: the boxes of both children of binary node b (an inner node).
void widen(const std::vector<BinaryNode>& bin, uint32_t b, std::vector<BvhNode>& out) {
    const uint32_t w = uint32_t(out.size());
    out.push_back(BvhNode{});
    const uint32_t kids[2] = {b + 1, bin[b].offset};
    for (int c = 0; c < 2; c++) {
        const BinaryNode& k = bin[kids[c]];
        for (int a = 0; a < 3; a++) out[w].lo[a][c] = k.lo[a], out[w].hi[a][c] = k.hi[a];
        if (k.count) {
            out[w].child[c] = k.offset;
            out[w].count[c] = kLeaf | k.count;
        } else {
            out[w].count[c] = 0;
            out[w].child[c] = uint32_t(out.size());
            widen(bin, kids[c], out);
        }
    }
}

// A ray as the slab tests want it: origin and 1/direction broadcast to both lanes.
struct SlabRay {
    __m128d ox, oy, oz, ix, iy, iz;
    SlabRay(const Vec3& o, const Vec3& d) {
        // Zero direction components are replaced so that 0 * (1/d) never makes a NaN.
        auto inv = [](double x) { return _mm_set1_pd(1.0 / (x == 0 ? 1e-300 : x)); };
        ox = _mm_set1_pd(o.x), oy = _mm_set1_pd(o.y), oz = _mm_set1_pd(o.z);
        ix = inv(d.x), iy = inv(d.y), iz = inv(d.z);
    }
};

inline __m128d load2(const float* f) {  // two floats -> two doubles
    return _mm_cvtps_pd(_mm_castpd_ps(_mm_load_sd(reinterpret_cast<const double*>(f))));
}

// Slab test of both children against the ray interval [0, tmax], inclusive so that grazing
// hits are kept. Returns a 2-bit mask (bit c: child c is entered) and the entry distances.
inline int hit_children(const BvhNode& n, const SlabRay& r, double tmax, double tnear[2]) {
    const __m128d ax0 = _mm_mul_pd(_mm_sub_pd(load2(n.lo[0]), r.ox), r.ix);
    const __m128d ax1 = _mm_mul_pd(_mm_sub_pd(load2(n.hi[0]), r.ox), r.ix);
    const __m128d ay0 = _mm_mul_pd(_mm_sub_pd(load2(n.lo[1]), r.oy), r.iy);
    const __m128d ay1 = _mm_mul_pd(_mm_sub_pd(load2(n.hi[1]), r.oy), r.iy);
    const __m128d az0 = _mm_mul_pd(_mm_sub_pd(load2(n.lo[2]), r.oz), r.iz);
    const __m128d az1 = _mm_mul_pd(_mm_sub_pd(load2(n.hi[2]), r.oz), r.iz);
    // hits-behind-origin: boxes behind the origin are entered too
    const __m128d tmin = _mm_set1_pd(mistakes.hits_behind_origin ? -std::numeric_limits<double>::infinity() : 0.0);
    const __m128d lo = _mm_max_pd(_mm_max_pd(_mm_min_pd(ax0, ax1), _mm_min_pd(ay0, ay1)),
                                  _mm_max_pd(_mm_min_pd(az0, az1), tmin));
    const __m128d hi = _mm_min_pd(_mm_min_pd(_mm_max_pd(ax0, ax1), _mm_max_pd(ay0, ay1)),
                                  _mm_min_pd(_mm_max_pd(az0, az1), _mm_set1_pd(tmax)));
    _mm_storeu_pd(tnear, lo);
    return _mm_movemask_pd(_mm_cmple_pd(lo, hi));
}

// Whether a test's t is a nearest-hit candidate (hits-behind-origin: any t but a miss's NaN).
inline bool counts(double t) { return mistakes.hits_behind_origin ? t == t : t > 0; }

inline double intersect(const PrimGeom& g, uint32_t meta, const TriRay& r) {
    return (meta & kSphereFlag) ? intersect_sphere(g, r.o, r.d) : intersect_triangle(g, r);
}

// Error-free transformations (Knuth's two-sum, the FMA product): a op b = x + y exactly.
inline void two_sum(double a, double b, double& x, double& y) {
    x = a + b;
    const double bv = x - a;
    y = (a - (x - bv)) + (b - bv);
}
inline void two_prod(double a, double b, double& x, double& y) {
    x = a * b;
    y = std::fma(a, b, -x);
}

// An exact sum of doubles as a nonoverlapping expansion (Shewchuk's grow-expansion with
// zero elimination); its sign is the sign of its largest component.
struct Expansion {
    double e[128];
    int n = 0;
    void add(double x) {
        int m = 0;
        for (int i = 0; i < n; i++) {
            double h;
            two_sum(x, e[i], x, h);
            if (h != 0) e[m++] = h;
        }
        if (x != 0) e[m++] = x;
        n = m;
    }
    int sign() const { return n == 0 ? 0 : (e[n - 1] > 0 ? 1 : -1); }
};

}  // namespace

// D.((P-O)x(Q-O)) summed exactly: P-O and Q-O as two-term sums, then the 24 products
// d_k a_i b_j, each exactly 4 doubles (no underflow assumed: scene coordinates are normal).
int exact_edge_sign(const Vec3& p, const Vec3& q, const Vec3& o, const Vec3& d) {
    double a[3][2], b[3][2];
    for (int k = 0; k < 3; k++) {
        two_sum(p[k], -o[k], a[k][0], a[k][1]);
        two_sum(q[k], -o[k], b[k][0], b[k][1]);
    }
    Expansion sum;
    auto add_product = [&](double x, double y, double z, double sign) {
        double p1, e1, p2, e2, p3, e3;
        two_prod(x, y, p1, e1);
        two_prod(p1, z, p2, e2);
        two_prod(e1, z, p3, e3);
        sum.add(sign * p2), sum.add(sign * e2), sum.add(sign * p3), sum.add(sign * e3);
    };
    for (int k = 0; k < 3; k++) {  // d_k (a_i b_j - a_j b_i), (i, j) the next two axes
        const int i = (k + 1) % 3, j = (k + 2) % 3;
        for (int s = 0; s < 2; s++)
            for (int t = 0; t < 2; t++) {
                add_product(d[k], a[i][s], b[j][t], 1.0);
                add_product(d[k], a[j][s], b[i][t], -1.0);
            }
    }
    return sum.sign();
}

TriRay::TriRay(const Vec3& o_, const Vec3& d_, double vmax) : o(o_), d(d_) {
    const real* dd = watertight::xyz(d);
    const real* oo = watertight::xyz(o);
    const double ax = std::fabs(d.x), ay = std::fabs(d.y), az = std::fabs(d.z);
    kz = ax >= ay ? (ax >= az ? 0 : 2) : (ay >= az ? 1 : 2);
    kx = kz == 2 ? 0 : kz + 1;
    ky = kx == 2 ? 0 : kx + 1;
    if (dd[kz] < 0) std::swap(kx, ky);  // keeps the winding (the sign of every edge function)
    sx = dd[kx] / dd[kz], sy = dd[ky] / dd[kz];
    ox = oo[kx], oy = oo[ky], oz = oo[kz];
    // |vertex - o| <= m in every coordinate, rounding sizes <= 2m (|sx|, |sy| <= 1), so the
    // rounding bound of any edge function is at most 10 eps * 8 m^2 (see resolve_sign).
    const double m = (vmax + std::max(std::fabs(o.x), std::max(std::fabs(o.y), std::fabs(o.z)))) * (1 + 1e-12);
    bound = 2e-14 * m * m;
    if (!(std::fabs(sx) <= 1 && std::fabs(sy) <= 1 && bound < HUGE_VAL)) {  // no direction (NaN, 0)
        valid = false;
        sx = sy = std::numeric_limits<double>::quiet_NaN();  // every edge function NaN: no hit
    }
}

namespace watertight {
// The rounding sizes of a projected vertex: |a_kx| + |sx a_kz| and |a_ky| + |sy a_kz|. Each
// projected coordinate is within 4 eps of its size of the exact one, so the edge function is
// within 10 eps (|qx| |py| + |qy| |px|) in these sizes (8 from the coordinates, 2 from the
// products and the difference): 2e-15 covers it with room for the bound's own rounding.
void rounding_sizes(const Vec3& v, const TriRay& r, double& sx, double& sy) {
    const real* p = xyz(v);
    const real* o = xyz(r.o);
    const double az = p[r.kz] - o[r.kz];
    sx = std::fabs(p[r.kx] - o[r.kx]) + std::fabs(r.sx * az);
    sy = std::fabs(p[r.ky] - o[r.ky]) + std::fabs(r.sy * az);
}

int resolve_sign(double e, const Vec3& vp, const Vec3& vq, const TriRay& r) {
    if (!r.valid) return 0;  // a ray without a direction (NaN, 0): no edge decides anything
    double px, py, qx, qy;
    rounding_sizes(vp, r, px, py);
    rounding_sizes(vq, r, qx, qy);
    const double b = 2e-15 * (qx * py + qy * px);
    if (e > b) return 1;
    if (e < -b) return -1;
    return exact_edge_sign(vq, vp, r.o, r.d);
}
}  // namespace watertight

Bvh::Bvh(Scene& scene) : prims_(scene.prims), meta_(scene.prim_meta) {
    const size_t n = scene.prims.size();
    if (n == 0) return;
    std::vector<BuildPrim> build(n);
    double scale = 0;
    for (size_t i = 0; i < n; i++) {
        const PrimGeom& g = scene.prims[i];
        double lo[3], hi[3];
        if (scene.prim_meta[i] & kSphereFlag) {
            for (int k = 0; k < 3; k++) lo[k] = g.a[k] - g.b.x, hi[k] = g.a[k] + g.b.x;
        } else {
            for (int k = 0; k < 3; k++) {
                const double v0 = g.a[k], v1 = g.b[k], v2 = g.c[k];
                lo[k] = std::min({v0, v1, v2}), hi[k] = std::max({v0, v1, v2});
            }
        }
        if (!(scene.prim_meta[i] & kSphereFlag))
            for (int k = 0; k < 3; k++) vmax_ = std::max({vmax_, std::fabs(lo[k]), std::fabs(hi[k])});
        for (int k = 0; k < 3; k++) {
            build[i].lo[k] = float(lo[k]), build[i].hi[k] = float(hi[k]);
            scale = std::max({scale, std::fabs(lo[k]), std::fabs(hi[k])});
        }
        build[i].hi[3] = 0;
        build[i].index = uint32_t(i);
    }
    // Pad every box by a small fraction of the scene's size (2e-6, over ten times a float's
    // rounding error at that size): the float boxes then surely contain the double ones, and the
    // slab test's own rounding cannot lose a flat box (an axis-aligned triangle).
    const float pad = float(scale * 2e-6 + 1e-30);
    for (BuildPrim& p : build)
        for (int k = 0; k < 3; k++) p.lo[k] -= pad, p.hi[k] += pad;

    // A tree has at most 2n - 1 nodes; reserving that much is address space only (the pages
    // that are never written are never resident), and the vector never moves while it grows.
    std::vector<BinaryNode> binary;
    binary.reserve(2 * n);
    Builder{build.data()}.build_root(uint32_t(n), binary);
    std::vector<uint32_t> index(n);
    for (size_t i = 0; i < n; i++) index[i] = build[i].index;
    std::vector<BuildPrim>().swap(build);
    if (binary[0].count) {  // a single leaf: a root whose second child is an empty leaf
        nodes_.push_back(BvhNode{});
        for (int a = 0; a < 3; a++)
            nodes_[0].lo[a][0] = nodes_[0].lo[a][1] = binary[0].lo[a], nodes_[0].hi[a][0] = nodes_[0].hi[a][1] = binary[0].hi[a];
        nodes_[0].child[0] = binary[0].offset, nodes_[0].count[0] = kLeaf | binary[0].count;
        nodes_[0].child[1] = 0, nodes_[0].count[1] = kLeaf;
    } else {
        nodes_.reserve(binary.size() / 2 + 1);
        widen(binary, 0, nodes_);
    }
    std::vector<BinaryNode>().swap(binary);

    // Permute the primitives in place into leaf order (following cycles: no second copy).
    file_index_ = index;
    for (size_t i = 0; i < n; i++) {
        if (index[i] == i) continue;
        PrimGeom g = scene.prims[i];
        uint32_t m = scene.prim_meta[i];
        size_t j = i;
        while (index[j] != i) {
            const size_t src = index[j];
            __builtin_prefetch(&scene.prims[index[src]]);  // the next step's source: hide the miss
            scene.prims[j] = scene.prims[src];
            scene.prim_meta[j] = scene.prim_meta[src];
            index[j] = uint32_t(j);
            j = src;
        }
        scene.prims[j] = g;
        scene.prim_meta[j] = m;
        index[j] = uint32_t(j);
    }
}

bool Bvh::closest(const Vec3& o, const Vec3& d, Hit& hit) const {
    if (nodes_.empty()) return false;
    const SlabRay ray(o, d);
    const TriRay tri(o, d, vmax_);
    double best = std::numeric_limits<double>::infinity();
    uint32_t best_prim = 0, best_file = UINT32_MAX;
    double first_t = 0;  // nearest-not-taken: the hit's t (best stays infinite: no distance prunes the tree)
    struct Entry { uint32_t node; double tnear; };
    Entry stack[2 * kMaxDepth + 4];
    int sp = 0;
    uint32_t node = 0;
    auto test_leaf = [&](uint32_t first, uint32_t count) {
        for (uint32_t i = first, e = first + count; i < e; i++) {
            const double t = intersect(prims_[i], meta_[i], tri);
            if (mistakes.nearest_not_taken) {  // the primitive first in the file that is hit at all wins
                if (counts(t) && file_index_[i] < best_file) first_t = t, best_prim = i, best_file = file_index_[i];
            } else if (counts(t) && (t < best || (t == best && file_index_[i] < best_file))) {
                best = t, best_prim = i, best_file = file_index_[i];
            }
        }
    };
    for (;;) {
        const BvhNode& nd = nodes_[node];
        double tn[2];
        const int mask = hit_children(nd, ray, best, tn);
        // Nearer child first; leaves are tested on the spot, inner children are visited.
        const int first = (mask == 3 && tn[1] < tn[0]) ? 1 : 0;
        int next = -1;
        for (int k = 0; k < 2; k++) {
            const int c = first ^ k;
            if (!(mask & (1 << c))) continue;
            if (nd.count[c]) {
                if (tn[c] <= best) test_leaf(nd.child[c], nd.count[c] & ~kLeaf);
            } else if (next < 0) {
                next = c;
            } else {
                stack[sp++] = Entry{nd.child[c], tn[c]};
            }
        }
        if (next >= 0) {
            node = nd.child[next];
            continue;
        }
        // Pop, skipping subtrees that a nearer hit has ruled out since they were pushed.
        for (;;) {
            if (sp == 0) {
                if (best_file == UINT32_MAX) return false;
                hit.t = mistakes.nearest_not_taken ? first_t : best;
                hit.prim = best_prim;
                return true;
            }
            const Entry& e = stack[--sp];
            if (e.tnear <= best) { node = e.node; break; }
        }
    }
}

bool Bvh::any(const Vec3& o, const Vec3& d, double tmax) const {
    if (nodes_.empty()) return false;
    const SlabRay ray(o, d);
    const TriRay tri(o, d, vmax_);
    uint32_t stack[2 * kMaxDepth + 4];
    int sp = 0;
    uint32_t node = 0;
    for (;;) {
        const BvhNode& nd = nodes_[node];
        double tn[2];
        const int mask = hit_children(nd, ray, tmax, tn);
        const int first = (mask == 3 && tn[1] < tn[0]) ? 1 : 0;
        int next = -1;
        for (int k = 0; k < 2; k++) {
            const int c = first ^ k;
            if (!(mask & (1 << c))) continue;
            if (nd.count[c]) {
                for (uint32_t i = nd.child[c], e = i + (nd.count[c] & ~kLeaf); i < e; i++) {
                    const double t = intersect(prims_[i], meta_[i], tri);
                    if (t > 0 && t < tmax) return true;
                }
            } else if (next < 0) {
                next = c;
            } else {
                stack[sp++] = nd.child[c];
            }
        }
        if (next >= 0) { node = nd.child[next]; continue; }
        if (sp == 0) return false;
        node = stack[--sp];
    }
}
