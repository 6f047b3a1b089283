// The names of the mistake switches (mistakes.h), compiled only into build/Raytracer-mistakes.
#include "mistakes.h"

#ifdef MISTAKES_AT_RUN_TIME
#include <algorithm>
#include <vector>

Mistakes mistakes;

namespace {

struct Switch {
    const char* id;
    bool Mistakes::*flag;
};

// In the catalogue's order; the Makefile's MISTAKE_IDS reads the ids from these lines.
const Switch kSwitches[] = {
    {"round-not-truncate", &Mistakes::round_not_truncate},
    {"no-clamp", &Mistakes::no_clamp},
    {"clamp-per-light", &Mistakes::clamp_per_light},
    {"clamp-per-bounce", &Mistakes::clamp_per_bounce},
    {"specular-gated", &Mistakes::specular_gated},
    {"phong-reflection-vector", &Mistakes::phong_reflection_vector},
    {"light-dir-unnormalized", &Mistakes::light_dir_unnormalized},
    {"half-vector-unnormalized", &Mistakes::half_vector_unnormalized},
    {"sphere-normal-unnormalized", &Mistakes::sphere_normal_unnormalized},
    {"inverse-distance", &Mistakes::inverse_distance},
    {"ambient-per-light", &Mistakes::ambient_per_light},
    {"ambient-missing", &Mistakes::ambient_missing},
    {"ambient-missing-in-reflections", &Mistakes::ambient_missing_in_reflections},
    {"backface-culling", &Mistakes::backface_culling},
    {"two-sided-lighting", &Mistakes::two_sided_lighting},
    {"nearest-not-taken", &Mistakes::nearest_not_taken},
    {"hits-behind-origin", &Mistakes::hits_behind_origin},
    {"not-watertight", &Mistakes::not_watertight},
    {"shadow-offset-normal", &Mistakes::shadow_offset_normal},
    {"no-shadow-offset", &Mistakes::no_shadow_offset},
    {"shadow-beyond-light", &Mistakes::shadow_beyond_light},
    {"one-shadow-all-lights", &Mistakes::one_shadow_all_lights},
    {"reflection-offset-normal", &Mistakes::reflection_offset_normal},
    {"no-pixel-half", &Mistakes::no_pixel_half},
    {"image-flipped", &Mistakes::image_flipped},
    {"image-mirrored", &Mistakes::image_mirrored},
    {"basis-unnormalized", &Mistakes::basis_unnormalized},
    {"square-pixels", &Mistakes::square_pixels},
    {"mirror-depth-off-by-one", &Mistakes::mirror_depth_off_by_one},
    {"reflection-miss-black", &Mistakes::reflection_miss_black},
    {"float-precision", &Mistakes::float_precision},
    {"crlf-unsupported", &Mistakes::crlf_unsupported},
    {"needs-final-newline", &Mistakes::needs_final_newline},
    {"needs-blank-lines", &Mistakes::needs_blank_lines},
    {"tags-in-order", &Mistakes::tags_in_order},
    {"tabs-unsupported", &Mistakes::tabs_unsupported},
    {"ids-from-one", &Mistakes::ids_from_one},
    {"singleton-required", &Mistakes::singleton_required},
};

// Sets where one switch undoes or hides another: no student tracer is both.
struct Exclusion {
    bool Mistakes::*a;
    bool Mistakes::*b;
    const char* reason;
};
const Exclusion kExclusions[] = {
    {&Mistakes::shadow_offset_normal, &Mistakes::no_shadow_offset,
     "shadow-offset-normal and no-shadow-offset exclude each other (one shadow ray origin)"},
    {&Mistakes::ambient_missing, &Mistakes::ambient_per_light,
     "ambient-missing excludes ambient-per-light (no ambient term to misplace)"},
    {&Mistakes::ambient_missing, &Mistakes::ambient_missing_in_reflections,
     "ambient-missing excludes ambient-missing-in-reflections (no ambient term to misplace)"},
    {&Mistakes::phong_reflection_vector, &Mistakes::half_vector_unnormalized,
     "phong-reflection-vector and half-vector-unnormalized exclude each other (Phong's term has no half vector)"},
    {&Mistakes::backface_culling, &Mistakes::two_sided_lighting,
     "backface-culling and two-sided-lighting exclude each other (no back face is left to light)"},
    {&Mistakes::no_clamp, &Mistakes::clamp_per_bounce,
     "no-clamp and clamp-per-bounce exclude each other (the last bounce's clamp leaves nothing to wrap)"},
};

#ifdef MISTAKE_FLOAT_PRECISION
constexpr bool kFloatBuild = true;
#else
constexpr bool kFloatBuild = false;
#endif

}  // namespace

std::string set_mistakes_from_name(const std::string& program) {
    const std::string base = program.substr(program.find_last_of('/') + 1);
    const std::string prefix = "Raytracer-";
    std::vector<std::string> ids;
    if (base.rfind(prefix, 0) == 0)
        for (size_t i = prefix.size(), end; i <= base.size(); i = end + 1) {
            end = std::min(base.find('+', i), base.size());
            ids.push_back(base.substr(i, end - i));
        }
    std::vector<std::string> canonical = ids;
    std::sort(canonical.begin(), canonical.end());
    canonical.erase(std::unique(canonical.begin(), canonical.end()), canonical.end());
    if (canonical != ids) {
        std::string name = prefix;
        for (const std::string& id : canonical) name += (name == prefix ? "" : "+") + id;
        return "ids must be sorted and distinct: " + name;
    }
    Mistakes set;
    for (const std::string& id : ids) {
        const Switch* s = std::find_if(std::begin(kSwitches), std::end(kSwitches),
                                       [&](const Switch& k) { return id == k.id; });
        if (s == std::end(kSwitches)) return "unknown mistake '" + id + "'";
        set.*(s->flag) = true;
    }
    for (const Exclusion& e : kExclusions)
        if (set.*(e.a) && set.*(e.b)) return e.reason;
    if (set.float_precision != kFloatBuild)
        return kFloatBuild ? "this build is float-precision's: its name must hold float-precision"
                           : "float-precision is a build of its own (build/Raytracer-mistakes-float)";
    mistakes = set;
    return "";
}

std::string mistake_ids() {
    std::string out;
    for (const Switch& s : kSwitches) out += (out.empty() ? "" : " ") + std::string(s.id);
    return out;
}
#endif
