#include "scene.hpp"

#include <algorithm>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace {
Vector3 ReadVector(std::istream& in) {
    Vector3 v;
    in >> v.x >> v.y >> v.z;
    return v;
}
}  // namespace

void Scene::Load(const std::string& path) {
    std::ifstream file(path);
    if (!file) throw std::runtime_error("cannot read " + path);
    std::string word;
    struct PendingSphere { int material, centre; double radius; };
    struct PendingTriangle { int material, a, b, c; };
    std::vector<PendingSphere> spheres;
    std::vector<PendingTriangle> triangles;
    while (file >> word) {
        if (word == "#BackgroundColor") background = ReadVector(file);
        else if (word == "#MaxRecursionDepth") file >> maxDepth;
        else if (word == "#ShadowRayEpsilon") file >> shadowEpsilon;
        else if (word == "#AmbientLight") ambientLight = ReadVector(file);
        else if (word == "#Camera") {
            eye = ReadVector(file); gaze = ReadVector(file); up = ReadVector(file);
            file >> left >> right >> bottom >> top >> distance >> width >> height;
        } else if (word == "#PointLight") {
            int id; file >> id;
            PointLight light;
            light.position = ReadVector(file);
            light.intensity = ReadVector(file);
            lights.push_back(light);
        } else if (word == "#Material") {
            int id; file >> id;
            Material m;
            m.ambient = ReadVector(file); m.diffuse = ReadVector(file);
            m.specular = ReadVector(file); m.mirror = ReadVector(file);
            file >> m.phongExponent;
            materials.push_back(m);
        } else if (word == "#VertexList") {
            std::string line;
            std::getline(file, line);
            while (file.peek() != '#' && std::getline(file, line)) {
                std::istringstream row(line);
                Vector3 v;
                if (row >> v.x >> v.y >> v.z) vertices.push_back(v);
            }
        } else if (word == "#Sphere") {
            PendingSphere s{}; int id;
            file >> id >> s.material >> s.centre >> s.radius;
            spheres.push_back(s);
        } else if (word == "#Triangle") {
            PendingTriangle t{}; int id;
            file >> id >> t.material >> t.a >> t.b >> t.c;
            triangles.push_back(t);
        }
    }
    for (const auto& s : spheres)
        shapes.push_back(std::make_unique<Sphere>(&materials.at(s.material - 1), vertices.at(s.centre - 1), s.radius));
    for (const auto& t : triangles)
        shapes.push_back(std::make_unique<Triangle>(&materials.at(t.material - 1), vertices.at(t.a - 1),
                                                    vertices.at(t.b - 1), vertices.at(t.c - 1)));
}

bool Scene::Closest(const Ray& ray, HitRecord& record) const {
    bool any = false;
    for (const auto& shape : shapes) any |= shape->Intersect(ray, record);
    return any;
}

bool Scene::Occluded(const Ray& ray, double maxT) const {
    HitRecord record;
    record.t = maxT;
    return std::any_of(shapes.begin(), shapes.end(), [&](const auto& s) { return s->Intersect(ray, record); });
}

Vector3 Scene::Shade(const Ray& ray, int depth) const {
    HitRecord hit;
    if (!Closest(ray, hit)) return depth == 0 ? background : Vector3();
    const Material& m = *hit.material;
    const Vector3 point = ray.At(hit.t);
    Vector3 colour = m.ambient * ambientLight;
    for (const PointLight& light : lights) {
        const Vector3 toLight = light.position - point;
        const double distance2 = toLight.Dot(toLight);
        const Vector3 l = toLight.Normalized();
        if (Occluded({point + hit.normal * shadowEpsilon, l}, std::sqrt(distance2))) continue;
        const Vector3 irradiance = light.intensity * (1.0 / distance2);
        const double diffuse = std::max(0.0, hit.normal.Dot(l));
        const Vector3 half = (l - ray.direction.Normalized()).Normalized();
        const double specular = std::pow(std::max(0.0, hit.normal.Dot(half)), m.phongExponent);
        colour += (m.diffuse * diffuse + m.specular * specular) * irradiance;
    }
    if (m.IsMirror() && depth < maxDepth) {
        const Vector3 d = ray.direction.Normalized();
        const Vector3 reflected = d - hit.normal * (2 * hit.normal.Dot(d));
        colour += m.mirror * Shade({point + hit.normal * shadowEpsilon, reflected}, depth + 1);
    }
    return colour;
}
