// The scene format as docs/scene-format.md defines it (the same contract the Python parser keeps).
#pragma once
#include <stdexcept>
#include <string>

#include "scene.h"

// A broken scene: `what()` is the whole line `FILE:LINE: message` (or `FILE: message`).
struct SceneError : std::runtime_error {
    using std::runtime_error::runtime_error;
};

// Reads, validates and resolves a scene. `path` is used verbatim in messages.
Scene parse_scene(const std::string& path);
