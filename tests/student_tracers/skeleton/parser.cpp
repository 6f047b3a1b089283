// Scene parser: docs/scene-format.md, message for message.
//
// The file is read once, line by line; every "reading" error is raised the moment its line is
// read, so the first one in file order wins. References (material ids, vertex indices) are only
// resolved after the whole file is read, because tags may come in any order.
#include "parser.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <string_view>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <unordered_map>

namespace {

enum TagKind { kBackground, kDepth, kEpsilon, kCamera, kMaterial, kAmbient, kLight, kVertexList,
               kSphere, kTriangle, kMesh, kTagCount };

enum ValueKind { kNumber, kInteger };

struct FieldSpec {
    const char* name;
    int count;
    ValueKind kind;
};

struct TagSpec {
    const char* name;
    std::vector<FieldSpec> fields;  // fixed fields, one line each
    const FieldSpec* repeated;      // lines after the fields (VertexList, Mesh), or null
    bool singleton;
};

const FieldSpec kVertexField{"vertex", 3, kNumber};
const FieldSpec kFaceField{"face", 3, kInteger};

const TagSpec kTags[kTagCount] = {
    {"#BackgroundColor", {{"colour", 3, kNumber}}, nullptr, true},
    {"#MaxRecursionDepth", {{"depth", 1, kInteger}}, nullptr, true},
    {"#ShadowRayEpsilon", {{"epsilon", 1, kNumber}}, nullptr, true},
    {"#Camera",
     {{"position", 3, kNumber}, {"gaze", 3, kNumber}, {"up", 3, kNumber}, {"near plane", 4, kNumber},
      {"near distance", 1, kNumber}, {"resolution", 2, kInteger}},
     nullptr, true},
    {"#Material",
     {{"id", 1, kInteger}, {"ambient", 3, kNumber}, {"diffuse", 3, kNumber}, {"specular", 3, kNumber},
      {"phong exponent", 1, kNumber}, {"mirror", 3, kNumber}},
     nullptr, false},
    {"#AmbientLight", {{"intensity", 3, kNumber}}, nullptr, true},
    {"#PointLight", {{"id", 1, kInteger}, {"position", 3, kNumber}, {"intensity", 3, kNumber}}, nullptr, false},
    {"#VertexList", {}, &kVertexField, false},
    {"#Sphere", {{"id", 1, kInteger}, {"material", 1, kInteger}, {"center", 1, kInteger}, {"radius", 1, kNumber}},
     nullptr, false},
    {"#Triangle", {{"id", 1, kInteger}, {"material", 1, kInteger}, {"vertices", 3, kInteger}}, nullptr, false},
    {"#Mesh", {{"id", 1, kInteger}, {"material", 1, kInteger}}, &kFaceField, false},
};

// Messages are built from tokens, which are views into the line being read.
std::string operator+(std::string a, std::string_view b) { return a.append(b); }
std::string operator+(const char* a, std::string_view b) { return std::string(a).append(b); }

bool is_digit(char c) { return c >= '0' && c <= '9'; }

// Number: [+-]?(digits[.digits?]|.digits)([eE][+-]?digits)?, finite in double precision.
bool parse_number(std::string_view tok, double& out) {
    size_t i = 0, n = tok.size();
    if (i < n && (tok[i] == '+' || tok[i] == '-')) i++;
    size_t int_digits = 0, frac_digits = 0;
    while (i < n && is_digit(tok[i])) { i++; int_digits++; }
    if (i < n && tok[i] == '.') {
        i++;
        while (i < n && is_digit(tok[i])) { i++; frac_digits++; }
    }
    if (int_digits == 0 && frac_digits == 0) return false;
    if (i < n && (tok[i] == 'e' || tok[i] == 'E')) {
        i++;
        if (i < n && (tok[i] == '+' || tok[i] == '-')) i++;
        size_t exp_digits = 0;
        while (i < n && is_digit(tok[i])) { i++; exp_digits++; }
        if (exp_digits == 0) return false;
    }
    if (i != n) return false;
    // The grammar above is a subset of from_chars' and strtod's: both round correctly. from_chars
    // takes no '+' and calls underflow out of range, where strtod (and Python) give 0: ask strtod.
    const char* first = tok.data() + (tok[0] == '+' ? 1 : 0);
    const auto res = std::from_chars(first, tok.data() + tok.size(), out);
    if (res.ec == std::errc() && res.ptr == tok.data() + tok.size()) return std::isfinite(out);
    out = std::strtod(std::string(tok).c_str(), nullptr);
    return std::isfinite(out);
}

// Integer: [+-]?digits that fits in 32 bits (signed).
bool parse_integer(std::string_view tok, long long& out) {
    size_t i = 0, n = tok.size();
    bool neg = false;
    if (i < n && (tok[i] == '+' || tok[i] == '-')) { neg = tok[i] == '-'; i++; }
    if (i == n) return false;
    long long v = 0;
    for (; i < n; i++) {
        if (!is_digit(tok[i])) return false;
        v = v * 10 + (tok[i] - '0');
        if (v > 2147483648LL) return false;
    }
    v = neg ? -v : v;
    if (v > 2147483647LL) return false;
    out = v;
    return true;
}

struct Face {
    int32_t v[3];  // 1-based vertex indices as written (spheres: v[0] is the centre)
    uint32_t object;
};

// A #Sphere, #Triangle or #Mesh: what its references need for resolution and messages.
struct Object {
    TagKind kind;
    std::string id_token;
    int material_id = 0;
    std::string material_token;
    uint32_t material_line = 0;
    double radius = 0;
    uint32_t face_begin = 0, face_end = 0;
};

class Parser {
  public:
    explicit Parser(const std::string& path) : path_(path) {}

    Scene run();

  private:
    [[noreturn]] void fail(uint32_t line, const std::string& message) const {
        if (line == 0) throw SceneError(path_ + ": " + message);
        throw SceneError(path_ + ":" + std::to_string(line) + ": " + message);
    }
    std::string tag_name() const { return kTags[tag_].name; }
    void start_tag(TagKind kind, uint32_t line);
    void finish_tag();  // at the next tag or the end of file: every fixed field must be there
    void read_line(const std::vector<std::string_view>& tokens, uint32_t line);
    void on_field(const FieldSpec& field, int index, const std::vector<std::string_view>& tokens, uint32_t line);
    void on_repeated(const std::vector<std::string_view>& tokens, uint32_t line);
    void check_duplicate(std::unordered_map<long long, uint32_t>& ids, std::string_view token, uint32_t line);
    std::string token_at(uint32_t line, int index) const;
    void resolve(Scene& scene);

    std::string path_;
    int tag_ = -1;  // the tag being read, or -1 before the first one
    uint32_t tag_line_ = 0;
    size_t field_ = 0;  // next fixed field of tag_
#ifdef MISTAKE_NEEDS_BLANK_LINES
    bool block_ended_ = false;  // a blank line has come since the tag line
#endif
    uint32_t singleton_line_[kTagCount] = {};

    double values_[4] = {};
    long long ints_[4] = {};

    Scene scene_;
    bool have_camera_ = false;
    std::vector<Vec3> vertices_;
    std::vector<Face> faces_;            // spheres, triangles and mesh faces, in file order
    std::vector<uint32_t> face_lines_;   // the line of each face (for vertex messages)
    std::vector<Object> objects_;
    std::unordered_map<long long, uint32_t> material_lines_, light_lines_, sphere_lines_, triangle_lines_,
        mesh_lines_;
    std::unordered_map<long long, uint32_t> material_index_;
    Material material_;
    long long material_id_ = 0;
    PointLight light_;
};

void Parser::start_tag(TagKind kind, uint32_t line) {
    finish_tag();
#ifdef MISTAKE_TAGS_IN_ORDER
    // This parser reads the blocks top-down in the sample files' order (kTags' order), then any
    // mix of objects (#Sphere, #Triangle, #Mesh).
    if (tag_ >= 0 && std::min<int>(kind, kSphere) < std::min<int>(tag_, kSphere))
        fail(line, std::string(kTags[kind].name) + " after " + tag_name() + ": tags must come in the sample files' order");
#endif
    if (kTags[kind].singleton) {
        if (singleton_line_[kind] != 0)
            fail(line, std::string(kTags[kind].name) + " given twice (first at line " +
                           std::to_string(singleton_line_[kind]) + ")");
        singleton_line_[kind] = line;
    }
    tag_ = kind;
    tag_line_ = line;
    field_ = 0;
#ifdef MISTAKE_NEEDS_BLANK_LINES
    block_ended_ = false;
#endif
    if (kind == kSphere || kind == kTriangle || kind == kMesh) {
        objects_.push_back(Object{});
        objects_.back().kind = kind;
        objects_.back().face_begin = objects_.back().face_end = uint32_t(faces_.size());
    }
}

void Parser::finish_tag() {
    if (tag_ < 0) return;
    const TagSpec& spec = kTags[tag_];
    if (field_ < spec.fields.size()) fail(tag_line_, tag_name() + ": missing " + spec.fields[field_].name);
}

void Parser::check_duplicate(std::unordered_map<long long, uint32_t>& ids, std::string_view token, uint32_t line) {
    auto it = ids.find(ints_[0]);
    if (it != ids.end())
        fail(line, tag_name() + ": id " + token + " already defined at line " + std::to_string(it->second));
    ids.emplace(ints_[0], line);
}

void Parser::read_line(const std::vector<std::string_view>& tokens, uint32_t line) {
#ifdef MISTAKE_NEEDS_BLANK_LINES
    // This parser reads a #VertexList's or #Mesh's lines up to a blank line: a tag line before
    // one is read as one more vertex or face (and refused as such).
    const bool in_list = tag_ >= 0 && kTags[tag_].repeated && field_ >= kTags[tag_].fields.size() && !block_ended_;
    if (tokens[0][0] == '#' && !in_list) {
#else
    if (tokens[0][0] == '#') {
#endif
        int kind = -1;
        for (int k = 0; k < kTagCount; k++)
            if (tokens[0] == kTags[k].name) kind = k;
        if (kind < 0) {
            finish_tag();  // an earlier incomplete tag is the earlier error
            fail(line, "unknown tag '" + tokens[0] + "'");
        }
        if (tokens.size() > 1) {
            finish_tag();
            fail(line, "unexpected '" + tokens[1] + "' after " + tokens[0]);
        }
        start_tag(TagKind(kind), line);
        return;
    }
    if (tag_ < 0) fail(line, "expected a tag, found '" + tokens[0] + "'");
    const TagSpec& spec = kTags[tag_];
    const FieldSpec* field;
    if (field_ < spec.fields.size()) field = &spec.fields[field_];
    else if (spec.repeated) field = spec.repeated;
    else fail(line, "expected a tag, found '" + tokens[0] + "'");

    if (int(tokens.size()) != field->count)
        fail(line, tag_name() + ": expected " + std::to_string(field->count) + " value(s) for " + field->name +
                       ", found " + std::to_string(tokens.size()));
    for (int i = 0; i < field->count; i++) {
        if (field->kind == kNumber) {
            if (!parse_number(tokens[i], values_[i]))
                fail(line, tag_name() + ": '" + tokens[i] + "' is not a number (" + field->name + ")");
        } else {
            if (!parse_integer(tokens[i], ints_[i]))
                fail(line, tag_name() + ": '" + tokens[i] + "' is not an integer (" + field->name + ")");
        }
    }
    if (field_ < spec.fields.size()) {
        on_field(*field, int(field_), tokens, line);
        field_++;
    } else {
        on_repeated(tokens, line);
    }
}

void Parser::on_field(const FieldSpec& field, int index, const std::vector<std::string_view>& tokens, uint32_t line) {
    Vec3 v(values_[0], values_[1], values_[2]);
    switch (tag_) {
    case kBackground: scene_.background = v; break;
    case kAmbient: scene_.ambient_light = v; break;
    case kDepth:
        if (ints_[0] < 0) fail(line, "#MaxRecursionDepth: depth must be >= 0, found " + tokens[0]);
        scene_.max_depth = int(ints_[0]);
        break;
    case kEpsilon:
        if (values_[0] < 0) fail(line, "#ShadowRayEpsilon: epsilon must be >= 0, found " + tokens[0]);
        scene_.epsilon = values_[0];
        break;
    case kCamera: {
        Camera& cam = scene_.camera;
        have_camera_ = true;
        switch (index) {
        case 0: cam.position = v; break;
        case 1:
            if (v.x == 0 && v.y == 0 && v.z == 0) fail(line, "#Camera: gaze is zero");
            cam.gaze = v;
            break;
        case 2: {
            // "Parallel" means exactly what the camera needs: u = normalize(cross(up, w)) exists.
            Vec3 w = -normalize(cam.gaze);
            if (!(length(cross(v, w)) > 0)) fail(line, "#Camera: up is parallel to gaze");
            cam.up = v;
            break;
        }
        case 3:
            if (values_[0] == values_[1] || values_[2] == values_[3])
                fail(line, "#Camera: the near plane is empty (left == right or bottom == top)");
            cam.left = values_[0], cam.right = values_[1], cam.bottom = values_[2], cam.top = values_[3];
            break;
        case 4:
            if (!(values_[0] > 0)) fail(line, "#Camera: near distance must be positive, found " + tokens[0]);
            cam.near_distance = values_[0];
            break;
        case 5:
            if (ints_[0] <= 0 || ints_[1] <= 0)
                fail(line, "#Camera: resolution must be positive, found " + tokens[0] + " x " + tokens[1]);
            if (ints_[0] * ints_[1] > (1LL << 26))
                fail(line, "#Camera: resolution " + tokens[0] + " x " + tokens[1] +
                               " is too large (at most 67108864 pixels)");
            cam.width = int(ints_[0]), cam.height = int(ints_[1]);
            break;
        }
        break;
    }
    case kMaterial:
        switch (index) {
        case 0:
            check_duplicate(material_lines_, tokens[0], line);
            material_ = Material{};
            material_id_ = ints_[0];
            break;
        case 1: material_.ambient = v; break;
        case 2: material_.diffuse = v; break;
        case 3: material_.specular = v; break;
        case 4: material_.phong = values_[0]; break;
        case 5:
            material_.mirror = v;
            material_.has_mirror = v.x != 0 || v.y != 0 || v.z != 0;
            material_index_[material_id_] = uint32_t(scene_.materials.size());
            scene_.materials.push_back(material_);
            break;
        }
        break;
    case kLight:
        switch (index) {
        case 0: check_duplicate(light_lines_, tokens[0], line); break;
        case 1: light_.position = v; break;
        case 2: light_.intensity = v; scene_.lights.push_back(light_); break;
        }
        break;
    case kSphere: case kTriangle: case kMesh: {
        Object& obj = objects_.back();
        if (index == 0) {
            check_duplicate(tag_ == kSphere ? sphere_lines_ : tag_ == kTriangle ? triangle_lines_ : mesh_lines_,
                            tokens[0], line);
            obj.id_token = tokens[0];
        } else if (index == 1) {
            obj.material_id = int(ints_[0]);
            obj.material_token = tokens[0];
            obj.material_line = line;
        } else if (tag_ == kSphere && index == 2) {
            faces_.push_back(Face{{int32_t(ints_[0]), 0, 0}, uint32_t(objects_.size() - 1)});
            face_lines_.push_back(line);
            obj.face_end = uint32_t(faces_.size());
        } else if (tag_ == kSphere && index == 3) {
            if (!(values_[0] > 0)) fail(line, "#Sphere " + obj.id_token + ": radius must be positive, found " + tokens[0]);
            obj.radius = values_[0];
        } else if (tag_ == kTriangle && index == 2) {
            faces_.push_back(Face{{int32_t(ints_[0]), int32_t(ints_[1]), int32_t(ints_[2])}, uint32_t(objects_.size() - 1)});
            face_lines_.push_back(line);
            obj.face_end = uint32_t(faces_.size());
        }
        break;
    }
    default: break;
    }
    (void)field;
}

void Parser::on_repeated(const std::vector<std::string_view>& tokens, uint32_t line) {
    (void)tokens;
    if (tag_ == kVertexList) {
        vertices_.emplace_back(values_[0], values_[1], values_[2]);
    } else {  // a #Mesh face
        faces_.push_back(Face{{int32_t(ints_[0]), int32_t(ints_[1]), int32_t(ints_[2])}, uint32_t(objects_.size() - 1)});
        face_lines_.push_back(line);
        objects_.back().face_end = uint32_t(faces_.size());
    }
}

// Splits on spaces, tabs and carriage returns (so CRLF files read like LF files).
#if defined(MISTAKE_CRLF_UNSUPPORTED) || defined(MISTAKE_TABS_UNSUPPORTED)
bool is_blank(char c) {
#ifdef MISTAKE_CRLF_UNSUPPORTED  // the '\r' stays in a line's last token: '#Camera\r' is no tag, '5\r' no number
    if (c == '\r') return false;
#endif
#ifdef MISTAKE_TABS_UNSUPPORTED  // a tab stays inside a token: '1\t2\t3' is one value
    if (c == '\t') return false;
#endif
    return c == ' ' || c == '\t' || c == '\r';
}

void split(const char* s, size_t n, std::vector<std::string_view>& tokens) {
    tokens.clear();
    size_t i = 0;
    while (i < n) {
        while (i < n && is_blank(s[i])) i++;
        size_t j = i;
        while (j < n && !is_blank(s[j])) j++;
        if (j > i) tokens.emplace_back(s + i, j - i);
        i = j;
    }
}
#else
void split(const char* s, size_t n, std::vector<std::string_view>& tokens) {
    tokens.clear();
    size_t i = 0;
    while (i < n) {
        while (i < n && (s[i] == ' ' || s[i] == '\t' || s[i] == '\r')) i++;
        size_t j = i;
        while (j < n && s[j] != ' ' && s[j] != '\t' && s[j] != '\r') j++;
        if (j > i) tokens.emplace_back(s + i, j - i);
        i = j;
    }
}
#endif

// Reads lines with POSIX getline; the callback gets the line without its '\n' and returns
// whether to go on. The callback may throw: the file and the buffer are released either way.
template <class F>
void for_each_line(const std::string& path, F&& callback, const std::function<void(const std::string&)>& on_error) {
    struct Reader {
        std::FILE* file = nullptr;
        char* buf = nullptr;
        size_t cap = 0;
        ~Reader() {
            std::free(buf);
            if (file) std::fclose(file);
        }
    } r;
    r.file = std::fopen(path.c_str(), "rb");
    if (!r.file) { on_error(std::strerror(errno)); return; }
    uint32_t line = 0;
    ssize_t len;
    errno = 0;
    while ((len = getline(&r.buf, &r.cap, r.file)) >= 0) {
        line++;
        size_t n = size_t(len);
#ifdef MISTAKE_NEEDS_FINAL_NEWLINE  // a last line without its '\n' is lost
        if (r.buf[n - 1] != '\n') break;
#endif
        if (n > 0 && r.buf[n - 1] == '\n') n--;
        if (!callback(r.buf, n, line)) return;
        errno = 0;
    }
    if (std::ferror(r.file)) on_error(std::strerror(errno ? errno : EIO));
}

// The index-th token of a line, read again from the file: only used to quote a token in a
// message, so faces need not keep their tokens.
std::string Parser::token_at(uint32_t wanted, int index) const {
    std::string result;
    std::vector<std::string_view> tokens;
    for_each_line(path_, [&](const char* s, size_t n, uint32_t line) {
        if (line != wanted) return true;
        split(s, n, tokens);
        if (index < int(tokens.size())) result = std::string(tokens[index]);
        return false;
    }, [](const std::string&) {});
    return result;
}

void Parser::resolve(Scene& scene) {
    const long long nverts = (long long)vertices_.size();
#ifdef MISTAKE_IDS_FROM_ONE  // a material id taken as a 1-based index into the materials in file order
    material_index_.clear();
    for (uint32_t i = 0; i < scene.materials.size(); i++) material_index_[i + 1] = i;
#endif
    scene.prims.reserve(faces_.size());
    scene.prim_meta.reserve(faces_.size());
    for (const Object& obj : objects_) {
        const std::string tag = std::string(kTags[obj.kind].name) + " " + obj.id_token;
        auto m = material_index_.find(obj.material_id);
        if (m == material_index_.end())
            fail(obj.material_line, tag + ": material " + obj.material_token + " is not defined");
        const int corners = obj.kind == kSphere ? 1 : 3;
        for (uint32_t f = obj.face_begin; f < obj.face_end; f++) {
            const Face& face = faces_[f];
            for (int k = 0; k < corners; k++) {
                if (face.v[k] < 1 || face.v[k] > nverts)
                    fail(face_lines_[f], tag + ": vertex " + token_at(face_lines_[f], k) +
                                             " does not exist (the scene has " + std::to_string(nverts) + " vertices)");
            }
            PrimGeom g;
            if (obj.kind == kSphere) {
                g.a = vertices_[face.v[0] - 1];
                g.b = Vec3(obj.radius, 0, 0);
                scene.prim_meta.push_back(m->second | kSphereFlag);
                scene.sphere_count++;
            } else {
                g.a = vertices_[face.v[0] - 1];
                g.b = vertices_[face.v[1] - 1];
                g.c = vertices_[face.v[2] - 1];
                scene.prim_meta.push_back(m->second);
                scene.triangle_count++;
            }
            scene.prims.push_back(g);
        }
    }
}

Scene Parser::run() {
    std::vector<std::string_view> tokens;
    for_each_line(path_, [&](const char* s, size_t n, uint32_t line) {
        split(s, n, tokens);
        if (!tokens.empty()) read_line(tokens, line);
#ifdef MISTAKE_NEEDS_BLANK_LINES
        else block_ended_ = true;
#endif
        return true;
    }, [&](const std::string& reason) { fail(0, "cannot read file: " + reason); });
    finish_tag();
    // The faces' memory goes as soon as the primitives are built (large meshes).
    resolve(scene_);
    std::vector<Face>().swap(faces_);
    std::vector<uint32_t>().swap(face_lines_);
    std::vector<Vec3>().swap(vertices_);
    if (!have_camera_) fail(0, "no #Camera in the scene");
    const char* defaults[][2] = {{"#BackgroundColor", "0 0 0"}, {"#MaxRecursionDepth", "0"},
                                 {"#ShadowRayEpsilon", "1e-3"}, {"#AmbientLight", "0 0 0"}};
    const TagKind kinds[] = {kBackground, kDepth, kEpsilon, kAmbient};
    for (int i = 0; i < 4; i++)
        if (singleton_line_[kinds[i]] == 0) {
#ifdef MISTAKE_SINGLETON_REQUIRED  // no defaults: every singleton tag must be there
            fail(0, std::string("no ") + defaults[i][0] + " in the scene");
#endif
            scene_.warnings.push_back(path_ + ": warning: no " + defaults[i][0] + ", using " + defaults[i][1]);
        }
    return std::move(scene_);
}

}  // namespace

Scene parse_scene(const std::string& path) { return Parser(path).run(); }
