// ./Raytracer [options] input.txt  -- the homework's ray tracer (see native/README.md).
#include <algorithm>
#include <malloc.h>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>

#include "bvh.h"
#include "parser.h"
#include "ppm.h"
#include "render.h"

namespace {

const char* kUsage =
    "usage: Raytracer [options] input.txt\n"
    "\n"
    "Renders a scene of the CENG ray-tracing homework format into a binary PPM.\n"
    "\n"
    "options:\n"
    "  -o FILE                  write the image to FILE (default: output.ppm in the current folder)\n"
    "  -j N                     render with N threads (default: all cores)\n"
    "  --reflection-miss MODE   what a reflected ray that hits nothing gives: background (default) or black\n"
    "  -q                       no summary line on stderr\n"
    "  -h, --help               show this help\n"
    "\n"
    "A broken scene is reported as FILE:LINE: message with exit status 2, and nothing is written.\n";

int usage_error(const std::string& message) {
    std::fprintf(stderr, "Raytracer: %s\n(try 'Raytracer --help')\n", message.c_str());
    return 2;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Peak resident memory of this process in MiB (VmHWM), or -1 where /proc is not there.
double peak_memory_mib() {
    std::FILE* f = std::fopen("/proc/self/status", "r");
    if (!f) return -1;
    char line[256];
    double kib = -1;
    while (std::fgets(line, sizeof line, f))
        if (std::strncmp(line, "VmHWM:", 6) == 0) kib = std::atof(line + 6);
    std::fclose(f);
    return kib < 0 ? -1 : kib / 1024;
}

bool parse_threads(const std::string& s, int& out) {
    if (s.empty() || s.size() > 6) return false;
    for (char c : s)
        if (c < '0' || c > '9') return false;
    out = std::atoi(s.c_str());
    return out > 0;
}

}  // namespace

int main(int argc, char** argv) {
    // Large blocks always straight from mmap, so that what the parser frees goes back to the
    // system before the BVH is built (glibc's default threshold grows and keeps it instead).
    mallopt(M_MMAP_THRESHOLD, 1 << 20);
    const auto t0 = std::chrono::steady_clock::now();
    std::string input, output = "output.ppm";
    int threads = int(std::thread::hardware_concurrency());
    if (threads <= 0) threads = 1;
    bool quiet = false, black_miss = false;
    bool options_done = false;
    for (int i = 1; i < argc; i++) {
        std::string arg = argv[i];
        std::string value;
        bool has_inline_value = false;
        if (!options_done && arg.rfind("--", 0) == 0 && arg.find('=') != std::string::npos) {
            value = arg.substr(arg.find('=') + 1);
            arg = arg.substr(0, arg.find('='));
            has_inline_value = true;
        }
        auto take_value = [&](std::string& out) {
            if (has_inline_value) { out = value; return true; }
            if (i + 1 >= argc) return false;
            out = argv[++i];
            return true;
        };
        if (options_done || arg == "-" || arg.empty() || arg[0] != '-') {
            if (!input.empty()) return usage_error("more than one input file ('" + input + "', '" + arg + "')");
            input = arg;
        } else if (arg == "--") {
            options_done = true;
        } else if (arg == "-h" || arg == "--help") {
            std::fputs(kUsage, stdout);
            return 0;
        } else if (arg == "-q" || arg == "--quiet") {
            quiet = true;
        } else if (arg == "-o" || arg == "--output") {
            if (!take_value(output) || output.empty()) return usage_error(arg + " needs a file name");
        } else if (arg == "-j" || arg == "--threads") {
            std::string n;
            if (!take_value(n) || !parse_threads(n, threads))
                return usage_error(arg + " needs a positive number of threads");
        } else if (arg == "--reflection-miss") {
            std::string mode;
            if (!take_value(mode)) return usage_error("--reflection-miss needs background or black");
            if (mode == "background") black_miss = false;
            else if (mode == "black") black_miss = true;
            else return usage_error("--reflection-miss must be background or black, not '" + mode + "'");
        } else {
            return usage_error("unknown option '" + arg + "'");
        }
    }
    if (input.empty()) return usage_error("no input file");

    Scene scene;
    try {
        scene = parse_scene(input);
    } catch (const SceneError& e) {
        std::fprintf(stderr, "%s\n", e.what());
        return 2;
    } catch (const std::bad_alloc&) {
        std::fprintf(stderr, "%s: cannot read file: out of memory\n", input.c_str());
        return 2;
    }
    for (const std::string& w : scene.warnings) std::fprintf(stderr, "%s\n", w.c_str());
    const double t_parse = seconds_since(t0);

    const auto t1 = std::chrono::steady_clock::now();
    Bvh bvh(scene);
    const double t_build = seconds_since(t1);

    const auto t2 = std::chrono::steady_clock::now();
    RenderOptions options;
    options.threads = threads;
    options.black_on_reflection_miss = black_miss;
    RenderStats stats;
    const std::vector<uint8_t> image = render(scene, bvh, options, stats);
    const double t_render = seconds_since(t2);

    const std::string err = write_ppm_atomic(output, scene.camera.width, scene.camera.height, image);
    if (!err.empty()) {
        std::fprintf(stderr, "Raytracer: cannot write '%s': %s\n", output.c_str(), err.c_str());
        return 1;
    }
    if (!quiet) {
        const double total = seconds_since(t0);
        std::fprintf(stderr,
                     "Raytracer: %dx%d, %zu triangles, %zu spheres, %zu lights, %d threads, "
                     "%llu rays (%.2f Mrays/s), parse %.3f s, bvh %.3f s, render %.3f s, total %.3f s, peak %.1f MiB -> %s\n",
                     scene.camera.width, scene.camera.height, scene.triangle_count, scene.sphere_count,
                     scene.lights.size(), std::min(threads, ((scene.camera.width + 15) / 16) * ((scene.camera.height + 15) / 16)), (unsigned long long)stats.rays,
                     t_render > 0 ? stats.rays / t_render * 1e-6 : 0.0, t_parse, t_build, t_render, total,
                     peak_memory_mib(), output.c_str());
    }
    return 0;
}
