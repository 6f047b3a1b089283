// Double-precision 3-vectors (of `real`, below). Every operation is written out component by
// component, left to right, so that the float64 reference tracer (tests/reference_tracer.py)
// can repeat it bit for bit.
#pragma once
#include <cmath>

// The type of geometry and shading. Only the float-precision mistake variant (native/README.md,
// "Mistake switches") makes it float.
#ifdef MISTAKE_FLOAT_PRECISION
using real = float;
#else
using real = double;
#endif

struct Vec3 {
    real x = 0, y = 0, z = 0;
    Vec3() = default;
    Vec3(real x_, real y_, real z_) : x(x_), y(y_), z(z_) {}
    real operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};

inline Vec3 operator+(const Vec3& a, const Vec3& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(const Vec3& a, const Vec3& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(const Vec3& a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(const Vec3& a, real s) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator/(const Vec3& a, real s) { return {a.x / s, a.y / s, a.z / s}; }
// Per-channel product of colours.
inline Vec3 mul(const Vec3& a, const Vec3& b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline real dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(const Vec3& a, const Vec3& b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline real length(const Vec3& a) { return std::sqrt(dot(a, a)); }
inline Vec3 normalize(const Vec3& a) { return a / length(a); }
