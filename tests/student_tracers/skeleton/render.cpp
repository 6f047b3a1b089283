#include "render.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <limits>
#include <system_error>
#include <thread>

// Mistake switches (native/README.md): pairs where one switch undoes or hides the other.
#if defined(MISTAKE_SHADOW_OFFSET_NORMAL) && defined(MISTAKE_NO_SHADOW_OFFSET)
#error "shadow-offset-normal and no-shadow-offset exclude each other (one shadow ray origin)"
#endif
#if defined(MISTAKE_AMBIENT_MISSING) && (defined(MISTAKE_AMBIENT_PER_LIGHT) || defined(MISTAKE_AMBIENT_MISSING_IN_REFLECTIONS))
#error "ambient-missing excludes ambient-per-light and ambient-missing-in-reflections (no ambient term to misplace)"
#endif
#if defined(MISTAKE_PHONG_REFLECTION_VECTOR) && defined(MISTAKE_HALF_VECTOR_UNNORMALIZED)
#error "phong-reflection-vector and half-vector-unnormalized exclude each other (Phong's term has no half vector)"
#endif
#if defined(MISTAKE_BACKFACE_CULLING) && defined(MISTAKE_TWO_SIDED_LIGHTING)
#error "backface-culling and two-sided-lighting exclude each other (no back face is left to light)"
#endif
#if defined(MISTAKE_NO_CLAMP) && defined(MISTAKE_CLAMP_PER_BOUNCE)
#error "no-clamp and clamp-per-bounce exclude each other (the last bounce's clamp leaves nothing to wrap)"
#endif

namespace {

#ifdef MISTAKE_NO_PIXEL_HALF  // the ray through the pixel's top-left corner
constexpr real kPixelCentre = 0;
#else
constexpr real kPixelCentre = 0.5;
#endif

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
#ifdef MISTAKE_SPHERE_NORMAL_UNNORMALIZED  // used everywhere the normal is: shading and mirrors
        Vec3 n = (meta & kSphereFlag) ? p - g.a : normalize(cross(g.b - g.a, g.c - g.a));
#else
        Vec3 n = (meta & kSphereFlag) ? (p - g.a) / g.b.x : normalize(cross(g.b - g.a, g.c - g.a));
#endif
#ifdef MISTAKE_TWO_SIDED_LIGHTING  // a triangle seen from behind gets the normal facing the ray
        if (!(meta & kSphereFlag) && dot(n, d) > 0) n = -n;
#endif
        const Vec3 wo = -d;

        Vec3 ambient = mul(mat.ambient, scene.ambient_light);
#ifdef MISTAKE_AMBIENT_MISSING
        ambient = Vec3(0, 0, 0);
#endif
#ifdef MISTAKE_AMBIENT_MISSING_IN_REFLECTIONS
        if (k > 0) ambient = Vec3(0, 0, 0);
#endif
#ifdef MISTAKE_AMBIENT_PER_LIGHT  // added inside the light loop instead, shadowed or not
        Vec3 colour(0, 0, 0);
#else
        Vec3 colour = ambient;
#endif
        for (const PointLight& light : scene.lights) {
#ifdef MISTAKE_AMBIENT_PER_LIGHT
            colour = colour + ambient;
#endif
            const Vec3 to_light = light.position - p;
            const real dist = length(to_light);
            const Vec3 l = to_light / dist;  // the shadow ray's direction in every variant
#ifdef MISTAKE_LIGHT_DIR_UNNORMALIZED
            const Vec3 ls = to_light;  // the light direction in n.l and h
#else
            const Vec3& ls = l;
#endif
#ifdef MISTAKE_PHONG_REFLECTION_VECTOR  // (r.wo)^p with r = reflect(-l, n), in place of (n.h)^p
            const Vec3 r = n * (2 * dot(n, ls)) - ls;
            const real n_dot_h = std::max(real(0), dot(r, wo));
#elif defined(MISTAKE_HALF_VECTOR_UNNORMALIZED)
            const real n_dot_h = std::max(real(0), dot(n, ls + wo));
#else
            const Vec3 h = normalize(ls + wo);
#endif
            const real n_dot_l = std::max(real(0), dot(n, ls));
#if !defined(MISTAKE_PHONG_REFLECTION_VECTOR) && !defined(MISTAKE_HALF_VECTOR_UNNORMALIZED)
            const real n_dot_h = std::max(real(0), dot(n, h));
#endif
#ifdef MISTAKE_INVERSE_DISTANCE
            const Vec3 irradiance = light.intensity / dist;
#else
            const Vec3 irradiance = light.intensity / (dist * dist);
#endif
#ifndef MISTAKE_ONE_SHADOW_ALL_LIGHTS  // (that student asks every light whether it is blocked)
            // A light facing neither the normal nor the half vector adds exactly 0 (pow(0, p) = 0
            // for p > 0, and a finite irradiance): no need to ask whether it is in shadow.
            if (n_dot_l == 0 && n_dot_h == 0 && mat.phong > 0 && std::isfinite(irradiance.x) &&
                std::isfinite(irradiance.y) && std::isfinite(irradiance.z))
                continue;
#endif
#if defined(MISTAKE_SHADOW_OFFSET_NORMAL)
            const Vec3 shadow_origin = p + n * scene.epsilon;
#elif defined(MISTAKE_NO_SHADOW_OFFSET)
            const Vec3 shadow_origin = p;
#else
            const Vec3 shadow_origin = p + l * scene.epsilon;
#endif
#ifdef MISTAKE_SHADOW_BEYOND_LIGHT
            const real shadow_reach = std::numeric_limits<real>::infinity();
#else
            const real shadow_reach = dist;
#endif
            rays++;
            if (bvh.any(shadow_origin, l, shadow_reach)) {
#ifdef MISTAKE_ONE_SHADOW_ALL_LIGHTS  // the student's loop: `colour = ambient; break;`
                colour = ambient;
                break;
#endif
                continue;
            }
            const real spec = std::pow(n_dot_h, mat.phong);
#ifdef MISTAKE_SPECULAR_GATED
            const real spec_gate = n_dot_l > 0 ? 1 : 0;
#else
            const real spec_gate = 1;
#endif
            const Vec3 brdf(mat.diffuse.x * n_dot_l + mat.specular.x * spec * spec_gate,
                            mat.diffuse.y * n_dot_l + mat.specular.y * spec * spec_gate,
                            mat.diffuse.z * n_dot_l + mat.specular.z * spec * spec_gate);
#ifdef MISTAKE_CLAMP_PER_LIGHT
            colour = colour + clamp_colour(mul(irradiance, brdf), -std::numeric_limits<real>::infinity(), 255);
#else
            colour = colour + mul(irradiance, brdf);
#endif
        }
#ifdef MISTAKE_CLAMP_PER_BOUNCE  // the local colour, and below the sum with the reflection
        colour = clamp_colour(colour, 0, 255);
#endif
#ifdef MISTAKE_MIRROR_DEPTH_OFF_BY_ONE
        if (mat.has_mirror && k <= scene.max_depth) {
#else
        if (mat.has_mirror && k < scene.max_depth) {
#endif
            const Vec3 r = d - n * (2 * dot(d, n));
#ifdef MISTAKE_REFLECTION_OFFSET_NORMAL
            const Vec3 reflected = trace(p + n * scene.epsilon, r, k + 1, reflection_miss);
#else
            const Vec3 reflected = trace(p + r * scene.epsilon, r, k + 1, reflection_miss);
#endif
            colour = colour + mul(mat.mirror, reflected);
        }
#ifdef MISTAKE_CLAMP_PER_BOUNCE
        colour = clamp_colour(colour, 0, 255);
#endif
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
#ifdef MISTAKE_BASIS_UNNORMALIZED  // the image plane scales with |cross(up, w)|
    const Vec3 u = cross(cam.up, w);
#else
    const Vec3 u = normalize(cross(cam.up, w));
#endif
    const Vec3 v = cross(w, u);
    const Vec3 m = e - w * cam.near_distance;
    const Vec3 q = m + u * cam.left + v * cam.top;
    [[maybe_unused]] const real du = cam.right - cam.left, dv = cam.top - cam.bottom;  // (square-pixels: no dv)

    bool black = options.black_on_reflection_miss;
#ifdef MISTAKE_REFLECTION_MISS_BLACK  // black is what this student's reflected miss gives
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
#ifdef MISTAKE_IMAGE_FLIPPED  // rows walked bottom-up: row j shows what row ny-1-j should
                const int jr = ny - 1 - j;
#else
                const int jr = j;
#endif
#ifdef MISTAKE_SQUARE_PIXELS  // a pixel taken to be as tall as it is wide
                const real sv = (jr + kPixelCentre) * du / nx;
#else
                const real sv = (jr + kPixelCentre) * dv / ny;
#endif
                uint8_t* row = image.data() + size_t(j) * size_t(nx) * 3;
                for (int i = i0; i < std::min(i0 + kTile, nx); i++) {
#ifdef MISTAKE_IMAGE_MIRRORED  // columns walked right to left
                    const int ir = nx - 1 - i;
#else
                    const int ir = i;
#endif
                    const real su = (ir + kPixelCentre) * du / nx;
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
