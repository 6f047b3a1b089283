// Binary PPM (P6, maxval 255), written to a temporary file beside the target and renamed into
// place only once complete: a failed run never leaves a partial file or clobbers an old one.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

// Returns an empty string on success, else the reason it failed.
std::string write_ppm_atomic(const std::string& path, int width, int height, const std::vector<uint8_t>& rgb);
