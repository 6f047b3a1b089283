#include <fstream>
#include <iostream>
#include "scene.hpp"

static int ToByte(double value) { return static_cast<int>(std::min(255.0, std::max(0.0, value))); }

int main(int argc, char* argv[]) {
    if (argc != 2) {
        std::cerr << "Usage: ./Raytracer input.txt" << std::endl;
        return 1;
    }
    Scene scene;
    try {
        scene.Load(argv[1]);
    } catch (const std::exception& e) {
        std::cerr << e.what() << std::endl;
        return 1;
    }
    const Vector3 w = (scene.gaze * -1.0).Normalized();
    const Vector3 u = scene.up.Cross(w).Normalized();
    const Vector3 v = w.Cross(u);
    const Vector3 corner = scene.eye - w * scene.distance + u * scene.left + v * scene.top;
    std::ofstream out("output.ppm");
    out << "P3\n" << scene.width << ' ' << scene.height << "\n255\n";
    for (int row = 0; row < scene.height; ++row) {
        for (int column = 0; column < scene.width; ++column) {
            const double su = (column + 0.5) * (scene.right - scene.left) / scene.width;
            const double sv = (row + 0.5) * (scene.top - scene.bottom) / scene.height;
            const Vector3 target = corner + u * su - v * sv;
            const Vector3 c = scene.Shade({scene.eye, target - scene.eye}, 0);
            out << ToByte(c.x) << ' ' << ToByte(c.y) << ' ' << ToByte(c.z) << '\n';
        }
    }
    return 0;
}
