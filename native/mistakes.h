// The mistake switches (native/README.md, "Mistake switches"): each breaks one rule of RULES.md on
// purpose, as a student's tracer does, for the diagnosis catalogue. In ./Raytracer every switch
// is the constant false, so no mistake's code is compiled in. build/Raytracer-mistakes has them
// all as flags, and takes the set from the name it is run under: Raytracer-<id>[+<id>...].
#pragma once
#include <string>

struct Mistakes {
    // output
    bool round_not_truncate = false, no_clamp = false, clamp_per_light = false, clamp_per_bounce = false;
    // shading
    bool specular_gated = false, phong_reflection_vector = false, light_dir_unnormalized = false,
         half_vector_unnormalized = false, sphere_normal_unnormalized = false, inverse_distance = false,
         ambient_per_light = false, ambient_missing = false, ambient_missing_in_reflections = false,
         two_sided_lighting = false;
    // intersection
    bool backface_culling = false, nearest_not_taken = false, hits_behind_origin = false, not_watertight = false;
    // shadows and mirrors
    bool shadow_offset_normal = false, no_shadow_offset = false, shadow_beyond_light = false,
         one_shadow_all_lights = false, reflection_offset_normal = false, mirror_depth_off_by_one = false,
         reflection_miss_black = false;
    // camera
    bool no_pixel_half = false, image_flipped = false, image_mirrored = false, basis_unnormalized = false,
         square_pixels = false;
    // precision: only the build with -DMISTAKE_FLOAT_PRECISION (vec3.h) accepts it
    bool float_precision = false;
    // input
    bool crlf_unsupported = false, needs_final_newline = false, needs_blank_lines = false, tags_in_order = false,
         tabs_unsupported = false, ids_from_one = false, singleton_required = false;
};

#ifdef MISTAKES_AT_RUN_TIME
extern Mistakes mistakes;  // set once, by main, before anything is read

// Sets `mistakes` from the program's path, ".../Raytracer-<id>[+<id>...]" (any other name: none).
// Returns why the name is refused, or "" when it is fine.
std::string set_mistakes_from_name(const std::string& program);

// The ids, space-separated, in the catalogue's order (for --help).
std::string mistake_ids();
#else
constexpr Mistakes mistakes{};
#endif
