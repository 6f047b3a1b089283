// The shading rules of RULES.md, one ray per pixel centre, rows spread over std::threads.
#pragma once
#include <cstdint>
#include <vector>

#include "bvh.h"
#include "mistakes.h"
#include "scene.h"

struct RenderOptions {
    int threads = 1;
    bool black_on_reflection_miss = false;  // --reflection-miss black
};

struct RenderStats {
    uint64_t rays = 0;  // primary + shadow + reflected
};

// Returns the image as 8-bit RGB rows, top row first.
std::vector<uint8_t> render(const Scene& scene, const Bvh& bvh, const RenderOptions& options, RenderStats& stats);

// RULES.md's output rule: floor(min(max(c, 0), 255)) (a NaN gives 0).
inline uint8_t to_8bit(double c) {
    if (mistakes.round_not_truncate) c = c + 0.5;
    if (mistakes.no_clamp) {  // (unsigned char)(int)c: 300 wraps to 44, -1 to 255
        // Out of int's range x86's conversion gives INT_MIN, whose low byte is 0.
        if (!(c > -2147483649.0 && c < 2147483648.0)) return 0;
        return uint8_t(int(c));
    }
    if (!(c > 0)) return 0;
    if (c >= 255) return 255;
    return uint8_t(c);  // truncation toward zero == floor for c > 0
}
