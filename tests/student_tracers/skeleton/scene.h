// The scene as the renderer needs it: resolved references, materials by index, primitives in
// file order (the order breaks exact ties between equally near hits, see bvh.h).
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "vec3.h"

struct Camera {
    Vec3 position, gaze, up;
    real left = 0, right = 0, bottom = 0, top = 0;
    real near_distance = 1;
    int width = 0, height = 0;
};

struct Material {
    Vec3 ambient, diffuse, specular, mirror;
    real phong = 1;
    bool has_mirror = false;  // mirror reflectance not all zero
};

struct PointLight {
    Vec3 position, intensity;
};

// One primitive of the scene. Triangles keep their three vertices exactly as the file gives
// them (the watertight test decides edges on the exact values); spheres keep centre and radius.
struct PrimGeom {
    Vec3 a, b, c;  // triangle: v0, v1, v2 in file order; sphere: centre, (radius, 0, 0), unused
};

constexpr uint32_t kSphereFlag = 0x80000000u;  // in Scene::prim_meta: the primitive is a sphere

struct Scene {
    Vec3 background;
    int max_depth = 0;
    real epsilon = 1e-3;
    Vec3 ambient_light;
    Camera camera;
    std::vector<Material> materials;
    std::vector<PointLight> lights;
    std::vector<PrimGeom> prims;      // file order
    std::vector<uint32_t> prim_meta;  // material index | kSphereFlag
    size_t triangle_count = 0, sphere_count = 0;
    std::vector<std::string> warnings;  // full lines, printed by the caller
};
