#include "bvh.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace {

constexpr int kBins = 16;
constexpr int kMaxLeaf = 8;
constexpr int kMaxDepth = 60;  // traversal stacks hold 2 entries per level
constexpr double kTraversalCost = 1.0;  // relative to one primitive test

struct Box {
    float lo[3], hi[3];
    void reset() {
        for (int k = 0; k < 3; k++) lo[k] = std::numeric_limits<float>::infinity(), hi[k] = -lo[k];
    }
    void grow(const Box& b) {
        for (int k = 0; k < 3; k++) lo[k] = std::min(lo[k], b.lo[k]), hi[k] = std::max(hi[k], b.hi[k]);
    }
    double area() const {
        const double x = double(hi[0]) - lo[0], y = double(hi[1]) - lo[1], z = double(hi[2]) - lo[2];
        return x * y + y * z + z * x;
    }
};

float round_down(double v) {
    float f = float(v);
    return f > v ? std::nextafter(f, -std::numeric_limits<float>::infinity()) : f;
}
float round_up(double v) {
    float f = float(v);
    return f < v ? std::nextafter(f, std::numeric_limits<float>::infinity()) : f;
}

struct Builder {
    std::vector<uint32_t>& index;
    const std::vector<Box>& boxes;
    std::vector<BvhNode>& nodes;

    float centroid(uint32_t p, int axis) const { return 0.5f * (boxes[p].lo[axis] + boxes[p].hi[axis]); }

    void build(uint32_t begin, uint32_t end, int depth) {
        const uint32_t node = uint32_t(nodes.size());
        nodes.push_back(BvhNode{});
        Box bounds, cbounds;
        bounds.reset();
        cbounds.reset();
        for (uint32_t i = begin; i < end; i++) {
            const uint32_t p = index[i];
            bounds.grow(boxes[p]);
            for (int k = 0; k < 3; k++) {
                const float c = centroid(p, k);
                cbounds.lo[k] = std::min(cbounds.lo[k], c);
                cbounds.hi[k] = std::max(cbounds.hi[k], c);
            }
        }
        for (int k = 0; k < 3; k++) nodes[node].lo[k] = bounds.lo[k], nodes[node].hi[k] = bounds.hi[k];
        const uint32_t n = end - begin;
        auto make_leaf = [&] { nodes[node].offset = begin; nodes[node].count = n; };
        if (n <= 1 || depth >= kMaxDepth) return make_leaf();

        // Binned SAH over the three axes at once.
        Box bin_box[3][kBins];
        uint32_t bin_count[3][kBins] = {};
        double scale[3];
        for (int k = 0; k < 3; k++) {
            for (int b = 0; b < kBins; b++) bin_box[k][b].reset();
            const double extent = double(cbounds.hi[k]) - cbounds.lo[k];
            scale[k] = extent > 0 ? kBins / extent : 0;
        }
        auto bin_of = [&](uint32_t p, int k) {
            const int b = int((double(centroid(p, k)) - cbounds.lo[k]) * scale[k]);
            return std::min(std::max(b, 0), kBins - 1);
        };
        for (uint32_t i = begin; i < end; i++) {
            const uint32_t p = index[i];
            for (int k = 0; k < 3; k++) {
                if (scale[k] == 0) continue;
                const int b = bin_of(p, k);
                bin_count[k][b]++;
                bin_box[k][b].grow(boxes[p]);
            }
        }
        double best_cost = std::numeric_limits<double>::infinity();
        int best_axis = -1, best_split = 0;
        for (int k = 0; k < 3; k++) {
            if (scale[k] == 0) continue;
            double right_area[kBins];
            uint32_t right_count[kBins];
            Box acc;
            acc.reset();
            uint32_t cnt = 0;
            for (int b = kBins - 1; b > 0; b--) {
                acc.grow(bin_box[k][b]);
                cnt += bin_count[k][b];
                right_area[b] = cnt ? acc.area() : 0;
                right_count[b] = cnt;
            }
            acc.reset();
            cnt = 0;
            for (int b = 0; b < kBins - 1; b++) {
                acc.grow(bin_box[k][b]);
                cnt += bin_count[k][b];
                if (cnt == 0 || right_count[b + 1] == 0) continue;
                const double cost = (cnt ? acc.area() * cnt : 0) + right_area[b + 1] * right_count[b + 1];
                if (cost < best_cost) best_cost = cost, best_axis = k, best_split = b + 1;
            }
        }
        const double area = bounds.area();
        const double leaf_cost = double(n);
        const double split_cost = area > 0 ? kTraversalCost + best_cost / area : leaf_cost;
        uint32_t mid;
        if (best_axis < 0) {
            // All centroids coincide: split the run in two if it is too long for a leaf.
            if (n <= kMaxLeaf) return make_leaf();
            mid = begin + n / 2;
        } else {
            if (n <= kMaxLeaf && split_cost >= leaf_cost) return make_leaf();
            uint32_t* first = index.data() + begin;
            uint32_t* cut = std::partition(first, index.data() + end,
                                           [&](uint32_t p) { return bin_of(p, best_axis) < best_split; });
            mid = uint32_t(cut - index.data());
            if (mid == begin || mid == end) mid = begin + n / 2;  // cannot happen with non-empty bins; be safe
        }
        build(begin, mid, depth + 1);
        nodes[node].offset = uint32_t(nodes.size());
        nodes[node].count = 0;
        build(mid, end, depth + 1);
    }
};

// Slab test against the ray interval [0, tmax]; inclusive so that grazing hits are kept.
inline bool hit_box(const BvhNode& n, const Vec3& o, const Vec3& inv, double tmax, double& tnear) {
    double t0 = (double(n.lo[0]) - o.x) * inv.x, t1 = (double(n.hi[0]) - o.x) * inv.x;
    double lo = std::min(t0, t1), hi = std::max(t0, t1);
    t0 = (double(n.lo[1]) - o.y) * inv.y, t1 = (double(n.hi[1]) - o.y) * inv.y;
    lo = std::max(lo, std::min(t0, t1)), hi = std::min(hi, std::max(t0, t1));
    t0 = (double(n.lo[2]) - o.z) * inv.z, t1 = (double(n.hi[2]) - o.z) * inv.z;
    lo = std::max(lo, std::min(t0, t1)), hi = std::min(hi, std::max(t0, t1));
    lo = std::max(lo, 0.0);
    hi = std::min(hi, tmax);
    tnear = lo;
    return lo <= hi;
}

// 1/d with zero components replaced so that 0 * inv never makes a NaN.
inline Vec3 inverse_direction(const Vec3& d) {
    auto inv = [](double x) { return 1.0 / (x == 0 ? 1e-300 : x); };
    return {inv(d.x), inv(d.y), inv(d.z)};
}

inline double intersect(const PrimGeom& g, uint32_t meta, const Vec3& o, const Vec3& d) {
    return (meta & kSphereFlag) ? intersect_sphere(g, o, d) : intersect_triangle(g, o, d);
}

}  // namespace

Bvh::Bvh(Scene& scene) : prims_(scene.prims), meta_(scene.prim_meta) {
    const size_t n = scene.prims.size();
    if (n == 0) return;
    std::vector<Box> boxes(n);
    double scale = 0;
    for (size_t i = 0; i < n; i++) {
        const PrimGeom& g = scene.prims[i];
        double lo[3], hi[3];
        if (scene.prim_meta[i] & kSphereFlag) {
            for (int k = 0; k < 3; k++) lo[k] = g.a[k] - g.b.x, hi[k] = g.a[k] + g.b.x;
        } else {
            for (int k = 0; k < 3; k++) {
                const double v0 = g.a[k], v1 = g.a[k] + g.b[k], v2 = g.a[k] + g.c[k];
                lo[k] = std::min({v0, v1, v2}), hi[k] = std::max({v0, v1, v2});
            }
        }
        for (int k = 0; k < 3; k++) {
            boxes[i].lo[k] = round_down(lo[k]), boxes[i].hi[k] = round_up(hi[k]);
            scale = std::max({scale, std::fabs(lo[k]), std::fabs(hi[k])});
        }
    }
    // Pad every box by a small fraction of the scene's size: slab tests have rounding errors of
    // their own and a flat box (an axis-aligned triangle) must still be entered.
    const double pad = scale * 1e-6 + 1e-30;
    for (Box& b : boxes)
        for (int k = 0; k < 3; k++) b.lo[k] = round_down(b.lo[k] - pad), b.hi[k] = round_up(b.hi[k] + pad);

    std::vector<uint32_t> index(n);
    for (size_t i = 0; i < n; i++) index[i] = uint32_t(i);
    nodes_.reserve(std::max<size_t>(1, n / 2));
    Builder{index, boxes, nodes_}.build(0, uint32_t(n), 0);
    std::vector<Box>().swap(boxes);
    nodes_.shrink_to_fit();

    // Permute the primitives in place into leaf order (following cycles: no second copy).
    file_index_ = index;
    for (size_t i = 0; i < n; i++) {
        if (index[i] == i) continue;
        PrimGeom g = scene.prims[i];
        uint32_t m = scene.prim_meta[i];
        size_t j = i;
        while (index[j] != i) {
            const size_t src = index[j];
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
    const Vec3 inv = inverse_direction(d);
    double best = std::numeric_limits<double>::infinity();
    uint32_t best_prim = 0, best_file = UINT32_MAX;
    uint32_t stack[2 * kMaxDepth + 4];
    int sp = 0;
    double tnear;
    if (!hit_box(nodes_[0], o, inv, best, tnear)) return false;
    uint32_t node = 0;
    for (;;) {
        const BvhNode& nd = nodes_[node];
        if (nd.count) {
            for (uint32_t i = nd.offset, e = nd.offset + nd.count; i < e; i++) {
                const double t = intersect(prims_[i], meta_[i], o, d);
                if (t > 0 && (t < best || (t == best && file_index_[i] < best_file)))
                    best = t, best_prim = i, best_file = file_index_[i];
            }
        } else {
            const uint32_t left = node + 1, right = nd.offset;
            double tl, tr;
            const bool hl = hit_box(nodes_[left], o, inv, best, tl);
            const bool hr = hit_box(nodes_[right], o, inv, best, tr);
            if (hl && hr) {
                if (tl <= tr) { stack[sp++] = right; node = left; }
                else { stack[sp++] = left; node = right; }
                continue;
            }
            if (hl) { node = left; continue; }
            if (hr) { node = right; continue; }
        }
        // Pop, skipping subtrees that a nearer hit has ruled out since they were pushed.
        for (;;) {
            if (sp == 0) {
                if (best_file == UINT32_MAX) return false;
                hit.t = best;
                hit.prim = best_prim;
                return true;
            }
            node = stack[--sp];
            if (hit_box(nodes_[node], o, inv, best, tnear)) break;
        }
    }
}

bool Bvh::any(const Vec3& o, const Vec3& d, double tmax) const {
    if (nodes_.empty()) return false;
    const Vec3 inv = inverse_direction(d);
    uint32_t stack[2 * kMaxDepth + 4];
    int sp = 0;
    stack[sp++] = 0;
    double tnear;
    while (sp) {
        const uint32_t node = stack[--sp];
        const BvhNode& nd = nodes_[node];
        if (!hit_box(nd, o, inv, tmax, tnear)) continue;
        if (nd.count) {
            for (uint32_t i = nd.offset, e = nd.offset + nd.count; i < e; i++) {
                const double t = intersect(prims_[i], meta_[i], o, d);
                if (t > 0 && t < tmax) return true;
            }
        } else {
            stack[sp++] = nd.offset;
            stack[sp++] = node + 1;
        }
    }
    return false;
}
