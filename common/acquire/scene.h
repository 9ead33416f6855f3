// Scenes: triangle meshes (through assimp) and built-in procedural scenes, in
// the unit-sphere coordinates every light field is built in.
//
// Coordinates: "unit" coordinates are the file's (or the generator's) model
// coordinates after the scene transform
//     p_unit = scale * (p_model - center)
// where (center, scale) come from the TIGHT minimum bounding sphere of all
// geometry (Welzl's algorithm on the vertices; analytic spheres included
// exactly), so the scene touches the unit sphere and lies inside it:
//     max |p_unit| == 1 (within 1e-9), the bounds are centred at the origin.
// SceneTransform is recorded in model headers so a model can be placed back in
// the file's frame.
//
// Colours are linear RGB. Texture images (sRGB files) are decoded to linear.
// Lights are directional (towards the light) or point lights, no attenuation.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "common/util/status.h"

namespace lf {

namespace model {
class ModelHeader;
}  // namespace model

struct BoundingSphere {
  glm::dvec3 center{0.0};
  double radius = 0;
};

// Minimum enclosing sphere of points (Welzl, iterative move-to-front, seeded
// shuffle: deterministic). Radius is then set to the exact maximum distance
// from the centre, so every point is inside. Empty input -> radius 0.
BoundingSphere MinimumBoundingSphere(std::span<const glm::dvec3> points);

struct Texture {
  int width = 0, height = 0;
  std::vector<float> rgb;  // linear, row-major, top row first (v = 1 at the top)
  // Bilinear, wrapping (repeat) in u and v; v = 0 is the bottom row (OpenGL/assimp).
  glm::vec3 Sample(float u, float v) const;
};

struct Material {
  std::string name;
  glm::vec3 diffuse{0.8f, 0.8f, 0.8f};  // albedo, multiplied by vertex colour / texture
  glm::vec3 specular{0.0f};             // Blinn-Phong highlight colour
  float shininess = 32.0f;
  float reflectivity = 0.0f;            // fraction of mirror reflection in [0, 1]
  int texture = -1;                     // index into Scene::textures, -1 for none
  // Procedural checkerboard in unit x/z when > 0 (squares of 1/checker_scale):
  // alternates `diffuse` and `diffuse2`.
  float checker_scale = 0.0f;
  glm::vec3 diffuse2{0.2f, 0.2f, 0.2f};
};

struct Light {
  enum class Kind { kDirectional, kPoint };
  Kind kind = Kind::kDirectional;
  glm::dvec3 vector{0, 1, 0};  // directional: towards the light (unit); point: position (unit coords)
  glm::vec3 color{1.0f};
  bool casts_shadows = true;
};

// An analytic sphere (built-in scenes), in unit coordinates.
struct SphereObject {
  glm::dvec3 center{0.0};
  double radius = 0;
  uint32_t material = 0;
};

struct SceneTransform {
  glm::dvec3 center{0.0};  // model-space centre of the bounding sphere
  double scale = 1.0;      // 1 / model-space radius
  glm::dvec3 ToUnit(const glm::dvec3& p) const { return scale * (p - center); }
  glm::dvec3 ToModel(const glm::dvec3& u) const { return u / scale + center; }
};

// A model file header's bounds (the scene's centre and radius in model space)
// and transform to unit coordinates (scale, translation) from the scene's
// transform: the same fields for every model kind.
void SetModelTransform(const SceneTransform& tf, model::ModelHeader* header);

struct Scene {
  std::string name;    // the built-in name or the mesh path
  std::string source;  // "builtin" or the assimp format (e.g. "ply")

  // Triangle geometry, unit coordinates.
  std::vector<glm::dvec3> positions;
  std::vector<glm::vec3> normals;   // per vertex; empty -> geometric normals
  std::vector<glm::vec3> colors;    // per vertex (linear); empty -> white
  std::vector<glm::vec2> uvs;       // per vertex; empty -> no texturing
  std::vector<glm::uvec3> triangles;
  std::vector<uint32_t> triangle_material;  // one per triangle

  std::vector<SphereObject> spheres;
  std::vector<Material> materials;
  std::vector<Texture> textures;
  std::vector<Light> lights;
  glm::vec3 ambient{0.12f};
  glm::vec3 background{0.0f};

  SceneTransform transform;  // model -> unit
  BoundingSphere bounds;     // in unit coordinates: centre ~0, radius 1

  // Load statistics.
  int64_t degenerate_triangles_dropped = 0;
  int meshes = 0;

  size_t triangle_count() const { return triangles.size(); }
};

struct BuiltinSceneInfo {
  const char* name;
  const char* description;
};
// The built-in scenes, for `lfbuild --list-scenes`.
std::span<const BuiltinSceneInfo> BuiltinScenes();
bool IsBuiltinScene(const std::string& name);

// A built-in scene by name, or else a mesh file through assimp (OBJ, PLY, glTF,
// COLLADA, ... whatever assimp reads). Errors name the file: NotFound (no such
// file or scene), Corruption (assimp cannot parse it), InvalidArgument (no
// triangles, non-finite vertex coordinates).
StatusOr<Scene> LoadScene(const std::string& name_or_path);
StatusOr<Scene> LoadMeshScene(const std::string& path);
StatusOr<Scene> MakeBuiltinScene(const std::string& name);

// Computes bounds over all geometry and maps the scene into the unit sphere
// (composing with the existing transform). Used by the loaders; exposed for
// scenes made in code (tests). InvalidArgument if the scene has no geometry.
Status NormalizeToUnitSphere(Scene* scene);

// The default light rig used for meshes (a shadowing key light, a fill light).
std::vector<Light> DefaultLights();

}  // namespace lf
