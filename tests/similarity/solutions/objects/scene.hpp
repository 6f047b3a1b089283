#pragma once
#include <string>
#include "geometry.hpp"

struct PointLight { Vector3 position, intensity; };

class Scene {
public:
    void Load(const std::string& path);
    Vector3 Shade(const Ray& ray, int depth) const;
    bool Occluded(const Ray& ray, double maxT) const;

    int width = 0, height = 0;
    Vector3 eye, gaze, up;
    double left = 0, right = 0, bottom = 0, top = 0, distance = 1;
private:
    bool Closest(const Ray& ray, HitRecord& record) const;

    Vector3 background, ambientLight;
    double shadowEpsilon = 1e-3;
    int maxDepth = 0;
    std::vector<Vector3> vertices;
    std::vector<Material> materials;
    std::vector<PointLight> lights;
    std::vector<std::unique_ptr<Shape>> shapes;
};
