// One translation unit, value types and algorithms: std::array vectors, std::variant shapes,
// std::optional hits, a table of tag readers.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <fstream>
#include <functional>
#include <iostream>
#include <map>
#include <numeric>
#include <optional>
#include <string>
#include <variant>
#include <vector>

namespace rt {

using vec = std::array<double, 3>;

constexpr vec operator+(vec a, vec b) { return {a[0] + b[0], a[1] + b[1], a[2] + b[2]}; }
constexpr vec operator-(vec a, vec b) { return {a[0] - b[0], a[1] - b[1], a[2] - b[2]}; }
constexpr vec operator*(vec a, double s) { return {a[0] * s, a[1] * s, a[2] * s}; }
constexpr vec hadamard(vec a, vec b) { return {a[0] * b[0], a[1] * b[1], a[2] * b[2]}; }
inline double dot(vec a, vec b) { return std::inner_product(a.begin(), a.end(), b.begin(), 0.0); }
constexpr vec cross(vec a, vec b) {
    return {a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
}
inline vec normalize(vec a) { return a * (1 / std::sqrt(dot(a, a))); }

struct material { vec ka, kd, ks, km; double p; };
struct ball { vec c; double r; int mat; };
struct tri { vec a, b, c; int mat; };
using shape = std::variant<ball, tri>;
struct light { vec at, power; };
struct hit { double t; vec n; int mat; };

struct world {
    vec bg{}, ambient{}, eye{}, gaze{}, up{};
    std::array<double, 5> plane{};  // l r b t distance
    int nx = 0, ny = 0, depth = 0;
    double eps = 1e-3;
    std::vector<vec> points;
    std::vector<material> mats;
    std::vector<light> lamps;
    std::vector<shape> shapes;
};

std::istream& operator>>(std::istream& in, vec& v) { return in >> v[0] >> v[1] >> v[2]; }

world parse(std::istream& in) {
    world w;
    std::vector<std::function<void()>> deferred;
    const std::map<std::string, std::function<void()>> readers{
        {"#BackgroundColor", [&] { in >> w.bg; }},
        {"#MaxRecursionDepth", [&] { in >> w.depth; }},
        {"#ShadowRayEpsilon", [&] { in >> w.eps; }},
        {"#AmbientLight", [&] { in >> w.ambient; }},
        {"#Camera", [&] {
             in >> w.eye >> w.gaze >> w.up;
             for (double& x : w.plane) in >> x;
             in >> w.nx >> w.ny;
         }},
        {"#PointLight", [&] { int id; light l; in >> id >> l.at >> l.power; w.lamps.push_back(l); }},
        {"#Material", [&] { int id; material m; in >> id >> m.ka >> m.kd >> m.ks >> m.km >> m.p; w.mats.push_back(m); }},
        {"#VertexList", [&] { for (vec v; in >> v;) w.points.push_back(v); in.clear(); }},
        {"#Sphere", [&] {
             int id, m, c; double r; in >> id >> m >> c >> r;
             deferred.push_back([&w, m, c, r] { w.shapes.push_back(ball{w.points.at(c - 1), r, m - 1}); });
         }},
        {"#Triangle", [&] {
             int id, m, a, b, c; in >> id >> m >> a >> b >> c;
             deferred.push_back([&w, m, a, b, c] {
                 w.shapes.push_back(tri{w.points.at(a - 1), w.points.at(b - 1), w.points.at(c - 1), m - 1});
             });
         }},
    };
    for (std::string word; in >> word;)
        if (auto it = readers.find(word); it != readers.end()) it->second();
    for (auto& f : deferred) f();
    return w;
}

std::optional<hit> intersect(const ball& s, vec o, vec d) {
    const vec f = o - s.c;
    const double a = dot(d, d), b = dot(f, d), c = dot(f, f) - s.r * s.r, q = b * b - a * c;
    if (q < 0) return std::nullopt;
    for (double t : {(-b - std::sqrt(q)) / a, (-b + std::sqrt(q)) / a})
        if (t > 0) return hit{t, normalize(o + d * t - s.c), s.mat};
    return std::nullopt;
}

std::optional<hit> intersect(const tri& s, vec o, vec d) {
    const vec e1 = s.b - s.a, e2 = s.c - s.a, n = cross(e1, e2);
    const double denom = dot(n, d);
    if (denom == 0) return std::nullopt;
    const double t = dot(n, s.a - o) / denom;
    const vec p = o + d * t;
    const bool inside = dot(cross(s.b - s.a, p - s.a), n) >= 0 && dot(cross(s.c - s.b, p - s.b), n) >= 0 &&
                        dot(cross(s.a - s.c, p - s.c), n) >= 0;
    if (t <= 0 || !inside) return std::nullopt;
    return hit{t, normalize(n), s.mat};
}

std::optional<hit> first_hit(const world& w, vec o, vec d) {
    std::optional<hit> best;
    for (const shape& s : w.shapes) {
        auto h = std::visit([&](const auto& x) { return intersect(x, o, d); }, s);
        if (h && (!best || h->t < best->t)) best = h;
    }
    return best;
}

vec colour(const world& w, vec o, vec d, int bounce) {
    const auto h = first_hit(w, o, d);
    if (!h) return bounce ? vec{} : w.bg;
    const material& m = w.mats[h->mat];
    const vec p = o + d * h->t, view = normalize(d) * -1;
    vec c = hadamard(m.ka, w.ambient);
    for (const light& l : w.lamps) {
        const vec to = l.at - p, dir = normalize(to);
        const double r2 = dot(to, to);
        if (auto s = first_hit(w, p + h->n * w.eps, dir); s && s->t * s->t < r2) continue;
        const vec e = l.power * (1 / r2);
        const double diff = std::max(0.0, dot(h->n, dir));
        const double spec = std::pow(std::max(0.0, dot(h->n, normalize(dir + view))), m.p);
        c = c + hadamard(m.kd * diff + m.ks * spec, e);
    }
    if (bounce < w.depth && dot(m.km, m.km) > 0) {
        const vec r = normalize(d) - h->n * (2 * dot(h->n, normalize(d)));
        c = c + hadamard(m.km, colour(w, p + h->n * w.eps, r, bounce + 1));
    }
    return c;
}

}  // namespace rt

int main(int argc, char** argv) {
    using namespace rt;  // its operators on std::array are not found by ADL
    if (argc < 2) return std::cerr << "give a scene file\n", 1;
    std::ifstream in(argv[1]);
    const rt::world w = rt::parse(in);
    const auto [l, r, b, t, dist] = w.plane;
    const rt::vec back = rt::normalize(w.gaze) * -1, side = rt::normalize(rt::cross(w.up, back));
    const rt::vec upv = rt::cross(back, side);
    const rt::vec q = w.eye - back * dist + side * l + upv * t;
    std::vector<std::uint8_t> pixels;
    pixels.reserve(3ull * w.nx * w.ny);
    for (int j = 0; j < w.ny; ++j)
        for (int i = 0; i < w.nx; ++i) {
            const rt::vec s = q + side * ((i + 0.5) * (r - l) / w.nx) - upv * ((j + 0.5) * (t - b) / w.ny);
            for (double v : rt::colour(w, w.eye, s - w.eye, 0))
                pixels.push_back(static_cast<std::uint8_t>(std::clamp(v, 0.0, 255.0)));
        }
    std::ofstream out("output.ppm", std::ios::binary);
    out << "P6\n" << w.nx << ' ' << w.ny << "\n255\n";
    out.write(reinterpret_cast<const char*>(pixels.data()), static_cast<std::streamsize>(pixels.size()));
}
