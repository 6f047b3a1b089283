#include "render.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <system_error>
#include <thread>

namespace {

inline Vec3 clamp_colour(const Vec3& c, real lo, real hi) {
    return {std::min(std::max(c.x, lo), hi), std::min(std::max(c.y, lo), hi), std::min(std::max(c.z, lo), hi)};
}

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
        // (sphere-normal-unnormalized: that normal is used everywhere, in shading and mirrors)
        const real radius = mistakes.sphere_normal_unnormalized ? 1 : g.b.x;
        Vec3 n = (meta & kSphereFlag) ? (p - g.a) / radius : normalize(cross(g.b - g.a, g.c - g.a));
        // two-sided-lighting: a triangle seen from behind gets the normal facing the ray
        if (mistakes.two_sided_lighting && !(meta & kSphereFlag) && dot(n, d) > 0) n = -n;
        const Vec3 wo = -d;

        Vec3 ambient = mul(mat.ambient, scene.ambient_light);
        if (mistakes.ambient_missing || (mistakes.ambient_missing_in_reflections && k > 0)) ambient = Vec3(0, 0, 0);
        // ambient-per-light: added inside the light loop instead, shadowed or not
        Vec3 colour = mistakes.ambient_per_light ? Vec3(0, 0, 0) : ambient;
        for (const PointLight& light : scene.lights) {
            if (mistakes.ambient_per_light) colour = colour + ambient;
            const Vec3 to_light = light.position - p;
            const real dist = length(to_light);
            const Vec3 l = to_light / dist;  // the shadow ray's direction in every variant
            const Vec3 ls = mistakes.light_dir_unnormalized ? to_light : l;  // the light direction in n.l and h
            real n_dot_h;
            if (mistakes.phong_reflection_vector) {  // (r.wo)^p with r = reflect(-l, n), in place of (n.h)^p
                const Vec3 r = n * (2 * dot(n, ls)) - ls;
                n_dot_h = std::max(real(0), dot(r, wo));
            } else if (mistakes.half_vector_unnormalized) {
                n_dot_h = std::max(real(0), dot(n, ls + wo));
            } else {
                n_dot_h = std::max(real(0), dot(n, normalize(ls + wo)));
            }
            const real n_dot_l = std::max(real(0), dot(n, ls));
            const Vec3 irradiance = light.intensity / (mistakes.inverse_distance ? dist : dist * dist);
            // A light facing neither the normal nor the half vector adds exactly 0 (pow(0, p) = 0
            // for p > 0, and a finite irradiance): no need to ask whether it is in shadow.
            // (one-shadow-all-lights: that student asks every light whether it is blocked)
            if (!mistakes.one_shadow_all_lights && n_dot_l == 0 && n_dot_h == 0 && mat.phong > 0 &&
                std::isfinite(irradiance.x) && std::isfinite(irradiance.y) && std::isfinite(irradiance.z))
                continue;
            const Vec3 shadow_origin = mistakes.shadow_offset_normal ? p + n * scene.epsilon
                                       : mistakes.no_shadow_offset   ? p
                                                                     : p + l * scene.epsilon;
            const real shadow_reach = mistakes.shadow_beyond_light ? std::numeric_limits<real>::infinity() : dist;
            rays++;
            if (bvh.any(shadow_origin, l, shadow_reach)) {
                if (mistakes.one_shadow_all_lights) {  // the student's loop: `colour = ambient; break;`
                    colour = ambient;
                    break;
                }
                continue;
            }
            const real spec = std::pow(n_dot_h, mat.phong);
            const real spec_gate = (mistakes.specular_gated && !(n_dot_l > 0)) ? 0 : 1;
            const Vec3 brdf(mat.diffuse.x * n_dot_l + mat.specular.x * spec * spec_gate,
                            mat.diffuse.y * n_dot_l + mat.specular.y * spec * spec_gate,
                            mat.diffuse.z * n_dot_l + mat.specular.z * spec * spec_gate);
            const Vec3 lit = mul(irradiance, brdf);
            colour = colour + (mistakes.clamp_per_light ? clamp_colour(lit, -std::numeric_limits<real>::infinity(), 255) : lit);
        }
        // clamp-per-bounce: the local colour, and below the sum with the reflection
        if (mistakes.clamp_per_bounce) colour = clamp_colour(colour, 0, 255);
        const bool deeper = k < scene.max_depth || (mistakes.mirror_depth_off_by_one && k == scene.max_depth);
        if (mat.has_mirror && deeper) {
            const Vec3 r = d - n * (2 * dot(d, n));
            const Vec3 offset = mistakes.reflection_offset_normal ? n : r;
            const Vec3 reflected = trace(p + offset * scene.epsilon, r, k + 1, reflection_miss);
            colour = colour + mul(mat.mirror, reflected);
        }
        if (mistakes.clamp_per_bounce) colour = clamp_colour(colour, 0, 255);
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
    const Vec3 up_cross_w = cross(cam.up, w);
    // basis-unnormalized: the image plane scales with |cross(up, w)|
    const Vec3 u = mistakes.basis_unnormalized ? up_cross_w : normalize(up_cross_w);
    const Vec3 v = cross(w, u);
    const Vec3 m = e - w * cam.near_distance;
    const Vec3 q = m + u * cam.left + v * cam.top;
    const real du = cam.right - cam.left, dv = cam.top - cam.bottom;
    const real pixel_centre = mistakes.no_pixel_half ? 0 : 0.5;  // (that mistake: the top-left corner)

    const bool black = options.black_on_reflection_miss || mistakes.reflection_miss_black;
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
                const int jr = mistakes.image_flipped ? ny - 1 - j : j;  // (flipped: rows walked bottom-up)
                // square-pixels: a pixel taken to be as tall as it is wide
                const real sv = mistakes.square_pixels ? (jr + pixel_centre) * du / nx : (jr + pixel_centre) * dv / ny;
                uint8_t* row = image.data() + size_t(j) * size_t(nx) * 3;
                for (int i = i0; i < std::min(i0 + kTile, nx); i++) {
                    const int ir = mistakes.image_mirrored ? nx - 1 - i : i;  // (mirrored: right to left)
                    const real su = (ir + pixel_centre) * du / nx;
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
