#include "render.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <system_error>
#include <thread>

namespace {

struct Tracer {
    const Scene& scene;
    const Bvh& bvh;
    Vec3 reflection_miss;  // what a reflected ray that hits nothing contributes
    uint64_t rays = 0;

    // Colour at the nearest hit of a ray with bounce count k, or `miss` when nothing is hit.
    Vec3 trace(const Vec3& o, const Vec3& d, int k, const Vec3& miss) {
        rays++;
        Hit hit;
        if (!bvh.closest(o, d, hit)) return miss;
        return shade(o, d, hit, k);
    }

    Vec3 shade(const Vec3& o, const Vec3& d, const Hit& hit, int k) {
        const PrimGeom& g = scene.prims[hit.prim];
        const uint32_t meta = scene.prim_meta[hit.prim];
        const Material& mat = scene.materials[meta & ~kSphereFlag];
        const Vec3 p = o + d * hit.t;
        const Vec3 n = (meta & kSphereFlag) ? (p - g.a) / g.b.x : normalize(cross(g.b - g.a, g.c - g.a));
        const Vec3 wo = -d;

        Vec3 colour = mul(mat.ambient, scene.ambient_light);
        for (const PointLight& light : scene.lights) {
            const Vec3 to_light = light.position - p;
            const double dist = length(to_light);
            const Vec3 l = to_light / dist;
            const Vec3 h = normalize(l + wo);
            const double n_dot_l = std::max(0.0, dot(n, l));
            const double n_dot_h = std::max(0.0, dot(n, h));
            const Vec3 irradiance = light.intensity / (dist * dist);
            // A light facing neither the normal nor the half vector adds exactly 0 (pow(0, p) = 0
            // for p > 0, and a finite irradiance): no need to ask whether it is in shadow.
            if (n_dot_l == 0 && n_dot_h == 0 && mat.phong > 0 && std::isfinite(irradiance.x) &&
                std::isfinite(irradiance.y) && std::isfinite(irradiance.z))
                continue;
#ifdef BREAK_NORMAL_OFFSET  // broken on purpose (build/Raytracer-normal-offset)
            const Vec3 shadow_origin = p + n * scene.epsilon;
#else
            const Vec3 shadow_origin = p + l * scene.epsilon;
#endif
            rays++;
            if (bvh.any(shadow_origin, l, dist)) continue;
            const double spec = std::pow(n_dot_h, mat.phong);
#ifdef BREAK_GATED_SPECULAR  // broken on purpose (build/Raytracer-gated-specular)
            const double spec_gate = n_dot_l > 0 ? 1.0 : 0.0;
#else
            const double spec_gate = 1.0;
#endif
            const Vec3 brdf(mat.diffuse.x * n_dot_l + mat.specular.x * spec * spec_gate,
                            mat.diffuse.y * n_dot_l + mat.specular.y * spec * spec_gate,
                            mat.diffuse.z * n_dot_l + mat.specular.z * spec * spec_gate);
            colour = colour + mul(irradiance, brdf);
        }
        if (mat.has_mirror && k < scene.max_depth) {
            const Vec3 r = d - n * (2 * dot(d, n));
            const Vec3 reflected = trace(p + r * scene.epsilon, r, k + 1, reflection_miss);
            colour = colour + mul(mat.mirror, reflected);
        }
        return colour;
    }
};

}  // namespace

std::vector<uint8_t> render(const Scene& scene, const Bvh& bvh, const RenderOptions& options, RenderStats& stats) {
    const Camera& cam = scene.camera;
    const int nx = cam.width, ny = cam.height;
    std::vector<uint8_t> image(size_t(nx) * size_t(ny) * 3);

    // Camera basis and image plane, in RULES.md's order of operations.
    const Vec3 e = cam.position;
    const Vec3 w = -normalize(cam.gaze);
    const Vec3 u = normalize(cross(cam.up, w));
    const Vec3 v = cross(w, u);
    const Vec3 m = e - w * cam.near_distance;
    const Vec3 q = m + u * cam.left + v * cam.top;
    const double du = cam.right - cam.left, dv = cam.top - cam.bottom;

    bool black = options.black_on_reflection_miss;
#ifdef BREAK_BLACK_MISS  // broken on purpose (build/Raytracer-black-miss): black is the default
    black = true;
#endif
    const Vec3 reflection_miss = black ? Vec3(0, 0, 0) : scene.background;

    // Work is handed out in small tiles rather than rows: neighbouring rays walk the same part of
    // the tree, so a tile keeps its nodes and primitives in cache.
    constexpr int kTile = 16;
    const int tiles_x = (nx + kTile - 1) / kTile, tiles_y = (ny + kTile - 1) / kTile;
    const int tile_count = tiles_x * tiles_y;
    std::atomic<int> next_tile{0};
    std::atomic<uint64_t> total_rays{0};
    auto worker = [&] {
        Tracer tracer{scene, bvh, reflection_miss};
        for (int tile; (tile = next_tile.fetch_add(1, std::memory_order_relaxed)) < tile_count;) {
            const int i0 = (tile % tiles_x) * kTile, j0 = (tile / tiles_x) * kTile;
            for (int j = j0; j < std::min(j0 + kTile, ny); j++) {
                const double sv = (j + 0.5) * dv / ny;
                uint8_t* row = image.data() + size_t(j) * size_t(nx) * 3;
                for (int i = i0; i < std::min(i0 + kTile, nx); i++) {
                    const double su = (i + 0.5) * du / nx;
                    const Vec3 s = q + u * su - v * sv;
                    const Vec3 d = normalize(s - e);
                    const Vec3 c = tracer.trace(e, d, 0, scene.background);
                    row[3 * i + 0] = to_8bit(c.x);
                    row[3 * i + 1] = to_8bit(c.y);
                    row[3 * i + 2] = to_8bit(c.z);
                }
            }
        }
        total_rays += tracer.rays;
    };
    const int threads = std::max(1, std::min(options.threads, tile_count));
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; t++) {
        try {
            pool.emplace_back(worker);
        } catch (const std::system_error&) {  // fewer threads than asked for: the rest share the work
            break;
        }
    }
    worker();
    for (std::thread& t : pool) t.join();
    stats.rays = total_rays;
    return image;
}
