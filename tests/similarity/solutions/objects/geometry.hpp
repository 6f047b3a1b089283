#pragma once
// Vectors, rays and the shapes of the scene, as small classes.
#include <cmath>
#include <memory>
#include <vector>

class Vector3 {
public:
    double x{}, y{}, z{};
    Vector3() = default;
    Vector3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
    Vector3 operator+(const Vector3& o) const { return {x + o.x, y + o.y, z + o.z}; }
    Vector3 operator-(const Vector3& o) const { return {x - o.x, y - o.y, z - o.z}; }
    Vector3 operator*(double s) const { return {x * s, y * s, z * s}; }
    Vector3 operator*(const Vector3& o) const { return {x * o.x, y * o.y, z * o.z}; }
    Vector3& operator+=(const Vector3& o) { x += o.x; y += o.y; z += o.z; return *this; }
    double Dot(const Vector3& o) const { return x * o.x + y * o.y + z * o.z; }
    Vector3 Cross(const Vector3& o) const { return {y * o.z - z * o.y, z * o.x - x * o.z, x * o.y - y * o.x}; }
    double Length() const { return std::sqrt(Dot(*this)); }
    Vector3 Normalized() const { return *this * (1.0 / Length()); }
};

struct Ray {
    Vector3 origin, direction;
    Vector3 At(double t) const { return origin + direction * t; }
};

struct Material {
    Vector3 ambient, diffuse, specular, mirror;
    double phongExponent = 1;
    bool IsMirror() const { return mirror.x > 0 || mirror.y > 0 || mirror.z > 0; }
};

struct HitRecord {
    double t = 1e300;
    Vector3 normal;
    const Material* material = nullptr;
};

class Shape {
public:
    explicit Shape(const Material* m) : material_(m) {}
    virtual ~Shape() = default;
    virtual bool Intersect(const Ray& ray, HitRecord& record) const = 0;
protected:
    const Material* material_;
};

class Sphere : public Shape {
public:
    Sphere(const Material* m, Vector3 centre, double radius) : Shape(m), centre_(centre), radius_(radius) {}
    bool Intersect(const Ray& ray, HitRecord& record) const override {
        const Vector3 oc = ray.origin - centre_;
        const double a = ray.direction.Dot(ray.direction);
        const double halfB = oc.Dot(ray.direction);
        const double c = oc.Dot(oc) - radius_ * radius_;
        const double discriminant = halfB * halfB - a * c;
        if (discriminant < 0) return false;
        double root = (-halfB - std::sqrt(discriminant)) / a;
        if (root <= 0) root = (-halfB + std::sqrt(discriminant)) / a;
        if (root <= 0 || root >= record.t) return false;
        record.t = root;
        record.normal = (ray.At(root) - centre_) * (1.0 / radius_);
        record.material = material_;
        return true;
    }
private:
    Vector3 centre_;
    double radius_;
};

class Triangle : public Shape {
public:
    Triangle(const Material* m, Vector3 a, Vector3 b, Vector3 c) : Shape(m), a_(a), b_(b), c_(c) {
        normal_ = (b_ - a_).Cross(c_ - a_).Normalized();
    }
    bool Intersect(const Ray& ray, HitRecord& record) const override {
        // Cramer's rule on [a-b | a-c | d] (beta, gamma, t) as in the lecture notes.
        const double A = a_.x - b_.x, B = a_.y - b_.y, C = a_.z - b_.z;
        const double D = a_.x - c_.x, E = a_.y - c_.y, F = a_.z - c_.z;
        const double G = ray.direction.x, H = ray.direction.y, I = ray.direction.z;
        const double J = a_.x - ray.origin.x, K = a_.y - ray.origin.y, L = a_.z - ray.origin.z;
        const double EIHF = E * I - H * F, GFDI = G * F - D * I, DHEG = D * H - E * G;
        const double M = A * EIHF + B * GFDI + C * DHEG;
        if (M == 0) return false;
        const double AKJB = A * K - J * B, JCAL = J * C - A * L, BLKC = B * L - K * C;
        const double t = -(F * AKJB + E * JCAL + D * BLKC) / M;
        if (t <= 0 || t >= record.t) return false;
        const double gamma = (I * AKJB + H * JCAL + G * BLKC) / M;
        if (gamma < 0 || gamma > 1) return false;
        const double beta = (J * EIHF + K * GFDI + L * DHEG) / M;
        if (beta < 0 || beta > 1 - gamma) return false;
        record.t = t;
        record.normal = normal_;
        record.material = material_;
        return true;
    }
private:
    Vector3 a_, b_, c_, normal_;
};
