// Built-in procedural scenes: need no files, so demos and tests run anywhere.
// Each is built in its own model coordinates and then normalised into the unit
// sphere like a mesh (NormalizeToUnitSphere); lights are set in unit coordinates.
#include <cmath>

#include "common/acquire/scene.h"

namespace lf {
namespace {

constexpr BuiltinSceneInfo kScenes[] = {
    {"spheres",
     "a mirror sphere, a glossy and a diffuse sphere, a box and a small sphere behind it on a checkered disc "
     "(occlusion, shadows, reflection)"},
    {"cube", "one cube with a different diffuse colour on each face (simple, exact geometry)"},
    {"torus", "a glossy torus with rainbow vertex colours (self-occlusion, smooth normals)"},
};

uint32_t AddMaterial(Scene* s, Material m) {
  s->materials.push_back(std::move(m));
  return static_cast<uint32_t>(s->materials.size() - 1);
}

// A Blinn-Phong material (with a mirror share `reflectivity`) added to *s;
// without `specular` a diffuse one.
uint32_t AddPhongMaterial(Scene* s, std::string name, const glm::vec3& diffuse,
                          const glm::vec3& specular = glm::vec3(0.0f), float shininess = 32.0f,
                          float reflectivity = 0.0f) {
  Material m;
  m.name = std::move(name);
  m.diffuse = diffuse;
  m.specular = specular;
  m.shininess = shininess;
  m.reflectivity = reflectivity;
  return AddMaterial(s, std::move(m));
}

void AddTriangle(Scene* s, const glm::dvec3& a, const glm::dvec3& b, const glm::dvec3& c, const glm::vec3& n,
                 uint32_t mat) {
  uint32_t base = static_cast<uint32_t>(s->positions.size());
  for (const auto* p : {&a, &b, &c}) {
    s->positions.push_back(*p);
    s->normals.push_back(n);
  }
  s->triangles.emplace_back(base, base + 1, base + 2);
  s->triangle_material.push_back(mat);
}

// An axis-aligned box of half-size h around c, rotated by `yaw` radians about y;
// `mats` gives the material of faces +x, -x, +y, -y, +z, -z.
void AddBox(Scene* s, const glm::dvec3& c, const glm::dvec3& h, double yaw, const uint32_t mats[6]) {
  const double cy = std::cos(yaw), sy = std::sin(yaw);
  auto rot = [&](const glm::dvec3& v) { return glm::dvec3(cy * v.x + sy * v.z, v.y, -sy * v.x + cy * v.z); };
  for (int axis = 0; axis < 3; ++axis) {
    for (int sign = 1; sign >= -1; sign -= 2) {
      glm::dvec3 n(0.0);
      n[axis] = sign;
      glm::dvec3 u(0.0), v(0.0);
      u[(axis + 1) % 3] = 1;
      v[(axis + 2) % 3] = 1;
      if (sign < 0) std::swap(u, v);  // keep counter-clockwise seen from outside
      glm::dvec3 fc = n * h;
      glm::dvec3 du = u * h, dv = v * h;
      glm::dvec3 p00 = c + rot(fc - du - dv), p10 = c + rot(fc + du - dv), p11 = c + rot(fc + du + dv),
                 p01 = c + rot(fc - du + dv);
      glm::vec3 nn(rot(n));
      uint32_t m = mats[2 * axis + (sign > 0 ? 0 : 1)];
      AddTriangle(s, p00, p10, p11, nn, m);
      AddTriangle(s, p00, p11, p01, nn, m);
    }
  }
}

Scene Spheres() {
  Scene s;
  Material floor;
  floor.name = "checker floor";
  floor.diffuse = glm::vec3(0.75f);
  floor.diffuse2 = glm::vec3(0.18f, 0.2f, 0.24f);
  floor.checker_scale = 5.0f;
  uint32_t floor_m = AddMaterial(&s, floor);
  uint32_t mirror_m = AddPhongMaterial(&s, "mirror", glm::vec3(0.08f), glm::vec3(0.5f), 200.0f, 0.85f);
  uint32_t red_m = AddPhongMaterial(&s, "glossy red", glm::vec3(0.7f, 0.08f, 0.06f), glm::vec3(0.45f), 60.0f, 0.1f);
  uint32_t blue_m = AddPhongMaterial(&s, "diffuse blue", glm::vec3(0.1f, 0.25f, 0.75f));
  uint32_t green_m = AddPhongMaterial(&s, "diffuse green", glm::vec3(0.15f, 0.6f, 0.15f));
  uint32_t yellow_m = AddPhongMaterial(&s, "box yellow", glm::vec3(0.8f, 0.6f, 0.12f));
  uint32_t orange_m = AddPhongMaterial(&s, "box orange", glm::vec3(0.85f, 0.35f, 0.08f));

  // Floor: a disc of radius 1.6 at y = 0, a fan of 96 triangles facing up.
  const int kSeg = 96;
  const double kFloor = 1.6;
  for (int i = 0; i < kSeg; ++i) {
    double a0 = 2 * M_PI * i / kSeg, a1 = 2 * M_PI * (i + 1) / kSeg;
    AddTriangle(&s, glm::dvec3(0, 0, 0), glm::dvec3(kFloor * std::cos(a1), 0, kFloor * std::sin(a1)),
                glm::dvec3(kFloor * std::cos(a0), 0, kFloor * std::sin(a0)), glm::vec3(0, 1, 0), floor_m);
  }
  s.spheres.push_back({glm::dvec3(0.45, 0.45, -0.15), 0.45, mirror_m});
  s.spheres.push_back({glm::dvec3(-0.6, 0.3, 0.4), 0.3, red_m});
  s.spheres.push_back({glm::dvec3(0.35, 0.2, 0.8), 0.2, blue_m});
  s.spheres.push_back({glm::dvec3(-0.95, 0.15, -0.85), 0.15, green_m});  // partly behind the box
  const uint32_t box_mats[6] = {yellow_m, yellow_m, orange_m, orange_m, yellow_m, yellow_m};
  AddBox(&s, glm::dvec3(-0.45, 0.25, -0.55), glm::dvec3(0.25), 0.5, box_mats);
  return s;
}

Scene Cube() {
  Scene s;
  const glm::vec3 colours[6] = {{0.8f, 0.15f, 0.1f}, {0.1f, 0.7f, 0.7f}, {0.15f, 0.75f, 0.15f},
                                {0.75f, 0.2f, 0.75f}, {0.15f, 0.25f, 0.85f}, {0.85f, 0.75f, 0.15f}};
  uint32_t mats[6];
  const char* names[6] = {"+x red", "-x cyan", "+y green", "-y magenta", "+z blue", "-z yellow"};
  for (int i = 0; i < 6; ++i) mats[i] = AddPhongMaterial(&s, names[i], colours[i]);
  AddBox(&s, glm::dvec3(0.0), glm::dvec3(0.5), 0.0, mats);
  return s;
}

Scene Torus() {
  Scene s;
  uint32_t mat = AddPhongMaterial(&s, "glossy torus", glm::vec3(1.0f), glm::vec3(0.35f), 40.0f);
  const int kU = 128, kV = 48;
  const double R = 1.0, r = 0.38;
  // Tilted 25 degrees about x so no view is edge-on to a symmetry plane.
  const double tilt = 25.0 * M_PI / 180.0, ct = std::cos(tilt), st = std::sin(tilt);
  auto tiltv = [&](const glm::dvec3& p) { return glm::dvec3(p.x, ct * p.y - st * p.z, st * p.y + ct * p.z); };
  for (int i = 0; i < kU; ++i) {
    double u = 2 * M_PI * i / kU;
    glm::vec3 hue(0.5f + 0.45f * std::cos(u), 0.5f + 0.45f * std::cos(u - 2.094f), 0.5f + 0.45f * std::cos(u + 2.094f));
    for (int j = 0; j < kV; ++j) {
      double v = 2 * M_PI * j / kV;
      glm::dvec3 n(std::cos(u) * std::cos(v), std::sin(v), std::sin(u) * std::cos(v));
      glm::dvec3 p = glm::dvec3(R * std::cos(u), 0, R * std::sin(u)) + r * n;
      s.positions.push_back(tiltv(p));
      s.normals.push_back(glm::vec3(tiltv(n)));
      s.colors.push_back(hue);
    }
  }
  for (int i = 0; i < kU; ++i)
    for (int j = 0; j < kV; ++j) {
      uint32_t a = i * kV + j, b = ((i + 1) % kU) * kV + j, c = ((i + 1) % kU) * kV + (j + 1) % kV,
               d = i * kV + (j + 1) % kV;
      s.triangles.emplace_back(a, d, c);
      s.triangles.emplace_back(a, c, b);
      s.triangle_material.push_back(mat);
      s.triangle_material.push_back(mat);
    }
  return s;
}

}  // namespace

std::span<const BuiltinSceneInfo> BuiltinScenes() { return kScenes; }

bool IsBuiltinScene(const std::string& name) {
  for (const auto& s : kScenes)
    if (name == s.name) return true;
  return false;
}

StatusOr<Scene> MakeBuiltinScene(const std::string& name) {
  Scene s;
  if (name == "spheres") s = Spheres();
  else if (name == "cube") s = Cube();
  else if (name == "torus") s = Torus();
  else return Status::NotFound("no built-in scene '" + name + "' (see 'lfbuild --list-scenes')");
  s.name = name;
  s.source = "builtin";
  s.meshes = 1;
  LF_RETURN_IF_ERROR(NormalizeToUnitSphere(&s));
  s.lights = DefaultLights();
  if (name == "spheres") {
    Light point;
    point.kind = Light::Kind::kPoint;
    point.vector = glm::dvec3(-0.8, 1.4, 0.9);
    point.color = glm::vec3(0.35f, 0.33f, 0.3f);
    point.casts_shadows = true;
    s.lights.push_back(point);
  }
  s.ambient = glm::vec3(0.1f);
  s.background = glm::vec3(0.05f, 0.06f, 0.08f);
  return s;
}

}  // namespace lf
