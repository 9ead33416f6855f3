#include <cmath>
#include <cstring>
#include <limits>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>

#include <chrono>

#include <gtest/gtest.h>

#include "common/acquire/scene.h"
#include "common/util/file.h"
#include "tests/util/temp_dir_test.h"

namespace lf {
namespace {

namespace fs = std::filesystem;
const std::string kModels = "/usr/share/assimp/models/";

void ExpectUnitBounds(const Scene& s) {
  EXPECT_NEAR(s.bounds.radius, 1.0, 1e-9) << s.name;
  EXPECT_EQ(s.bounds.center, glm::dvec3(0.0));
  double r = 0;
  for (const auto& p : s.positions) r = std::max(r, glm::length(p));
  for (const auto& sp : s.spheres) r = std::max(r, glm::length(sp.center) + sp.radius);
  EXPECT_LE(r, 1.0 + 1e-9) << s.name;
  EXPECT_NEAR(r, 1.0, 1e-9) << s.name;  // tight: something touches the sphere
  EXPECT_EQ(s.triangle_material.size(), s.triangles.size());
  for (const auto& t : s.triangles)
    for (int k = 0; k < 3; ++k) ASSERT_LT(t[k], s.positions.size());
}

TEST(BoundingSphere, KnownConfigurations) {
  std::vector<glm::dvec3> two = {{-1, 0, 0}, {3, 0, 0}};
  BoundingSphere b = MinimumBoundingSphere(two);
  EXPECT_NEAR(b.radius, 2.0, 1e-12);
  EXPECT_NEAR(b.center.x, 1.0, 1e-12);
  // Cube corners: radius sqrt(3) for half-size 1; the box's own bounding sphere.
  std::vector<glm::dvec3> cube;
  for (int i = 0; i < 8; ++i) cube.emplace_back(i & 1 ? 1 : -1, i & 2 ? 1 : -1, i & 4 ? 1 : -1);
  b = MinimumBoundingSphere(cube);
  EXPECT_NEAR(b.radius, std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(glm::length(b.center), 0.0, 1e-12);
  // A regular tetrahedron is tighter than its bounding box's sphere.
  std::vector<glm::dvec3> tet = {{1, 1, 1}, {1, -1, -1}, {-1, 1, -1}, {-1, -1, 1}};
  b = MinimumBoundingSphere(tet);
  EXPECT_NEAR(b.radius, std::sqrt(3.0), 1e-12);
  // An obtuse triangle: the sphere on its longest edge, not the circumsphere.
  std::vector<glm::dvec3> obtuse = {{-1, 0, 0}, {1, 0, 0}, {0, 0.1, 0}};
  b = MinimumBoundingSphere(obtuse);
  EXPECT_NEAR(b.radius, 1.0, 1e-12);
  // Points inside a known sphere plus its 4 "poles": the known sphere.
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  std::vector<glm::dvec3> pts = {{2, 0, 0}, {-2, 0, 0}, {0, 2, 0}, {0, 0, 2}};
  for (int i = 0; i < 5000; ++i) pts.emplace_back(u(rng), u(rng), u(rng));
  b = MinimumBoundingSphere(pts);
  EXPECT_NEAR(b.radius, 2.0, 1e-9);
  EXPECT_TRUE(MinimumBoundingSphere(std::vector<glm::dvec3>{}).radius == 0);
  b = MinimumBoundingSphere(std::vector<glm::dvec3>{{5, 5, 5}});
  EXPECT_EQ(b.radius, 0.0);
}

TEST(BoundingSphere, RandomCloudsAreTightAndContaining) {
  std::mt19937 rng(11);
  std::normal_distribution<double> n(0, 1);
  for (int trial = 0; trial < 20; ++trial) {
    std::vector<glm::dvec3> pts;
    for (int i = 0; i < 300; ++i) pts.emplace_back(n(rng), 0.3 * n(rng), 2 * n(rng));
    BoundingSphere b = MinimumBoundingSphere(pts);
    int on_boundary = 0;
    for (auto& p : pts) {
      double d = glm::length(p - b.center);
      EXPECT_LE(d, b.radius * (1 + 1e-12));
      if (d > b.radius * (1 - 1e-9)) ++on_boundary;
    }
    EXPECT_GE(on_boundary, 2);  // a minimal sphere touches at least 2 points
    // No smaller sphere: moving the centre a little in any axis direction makes
    // the farthest point farther.
    for (int axis = 0; axis < 3; ++axis)
      for (double step : {1e-4, -1e-4}) {
        glm::dvec3 c = b.center;
        c[axis] += step;
        double r = 0;
        for (auto& p : pts) r = std::max(r, glm::length(p - c));
        EXPECT_GE(r, b.radius - 1e-12);
      }
  }
}

TEST(BuiltinScenes, AllLoadIntoTheUnitSphere) {
  ASSERT_GE(BuiltinScenes().size(), 2u);
  for (const auto& info : BuiltinScenes()) {
    auto s = LoadScene(info.name);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    EXPECT_EQ(s->source, "builtin");
    EXPECT_FALSE(s->lights.empty());
    ExpectUnitBounds(*s);
  }
  auto sp = MakeBuiltinScene("spheres");
  ASSERT_TRUE(sp.ok());
  EXPECT_GE(sp->spheres.size(), 3u);
  bool reflective = false, glossy = false;
  for (auto& m : sp->materials) {
    reflective |= m.reflectivity > 0.5f;
    glossy |= m.specular != glm::vec3(0.0f);
  }
  EXPECT_TRUE(reflective);
  EXPECT_TRUE(glossy);
  auto cube = MakeBuiltinScene("cube");
  ASSERT_TRUE(cube.ok());
  EXPECT_EQ(cube->triangles.size(), 12u);
  // Cube of side 1 -> radius sqrt(3)/2 -> scale 2/sqrt(3).
  EXPECT_NEAR(cube->transform.scale, 2.0 / std::sqrt(3.0), 1e-12);
  auto missing = LoadScene("no-such-scene-or-file");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), Status::Code::kNotFound);
  EXPECT_NE(missing.status().message().find("no-such-scene-or-file"), std::string::npos);
}

struct MeshCase {
  const char* path;
  size_t min_tris, max_tris;
};

TEST(MeshScenes, TestModelsLoad) {
  const MeshCase cases[] = {
      {"PLY/Wuson.ply", 3732, 3732},
      {"OBJ/spider.obj", 1300, 1400},
      {"Collada/teapots.DAE", 1000, 100000},
      {"Collada/duck.dae", 4000, 5000},
      {"glTF2/BoxTextured-glTF/BoxTextured.gltf", 12, 12},
      {"glTF/BoxTextured-glTF-Embedded/BoxTextured.gltf", 12, 12},
  };
  for (const auto& c : cases) {
    std::string path = kModels + c.path;
    if (!fs::exists(path)) {
      ADD_FAILURE() << "missing test model " << path << " (install assimp-testmodels)";
      continue;
    }
    auto s = LoadMeshScene(path);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    EXPECT_GE(s->triangles.size(), c.min_tris) << c.path;
    EXPECT_LE(s->triangles.size(), c.max_tris) << c.path;
    ExpectUnitBounds(*s);
    // The transform maps model space back: ToUnit(ToModel(p)) == p.
    glm::dvec3 p = s->positions[0];
    glm::dvec3 q = s->transform.ToUnit(s->transform.ToModel(p));
    EXPECT_NEAR(glm::length(p - q), 0.0, 1e-12);
  }
}

TEST(MeshScenes, TexturesAndColours) {
  // glTF with an external PNG texture and one with an embedded (data URI) one.
  for (const char* p : {"glTF2/BoxTextured-glTF/BoxTextured.gltf", "glTF/BoxTextured-glTF-Embedded/BoxTextured.gltf",
                        "Collada/duck.dae"}) {
    auto s = LoadMeshScene(kModels + p);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    ASSERT_EQ(s->textures.size(), 1u) << p;
    EXPECT_GT(s->textures[0].width, 0);
    EXPECT_EQ(s->uvs.size(), s->positions.size());
    bool used = false;
    for (auto& m : s->materials) used |= m.texture == 0;
    EXPECT_TRUE(used);
  }
  auto pc = LoadMeshScene(kModels + "PLY/float-color.ply");
  if (pc.ok()) { EXPECT_EQ(pc->colors.size(), pc->positions.size()); }
}

TEST(Texture, SampleWrapsAndInterpolates) {
  Texture t;
  t.width = 2;
  t.height = 1;
  t.rgb = {0, 0, 0, 1, 1, 1};
  EXPECT_NEAR(t.Sample(0.25f, 0.5f).x, 0.0f, 1e-6);
  EXPECT_NEAR(t.Sample(0.75f, 0.5f).x, 1.0f, 1e-6);
  EXPECT_NEAR(t.Sample(0.5f, 0.5f).x, 0.5f, 1e-6);
  EXPECT_NEAR(t.Sample(1.25f, 0.5f).x, 0.0f, 1e-6);   // wraps
  EXPECT_NEAR(t.Sample(-0.25f, 0.5f).x, 1.0f, 1e-6);  // wraps negative
  EXPECT_TRUE(std::isfinite(t.Sample(NAN, 0.5f).x));
}

using BadMeshTest = testing::TempDirTest;

// Refused with a message that names `path`.
void ExpectRefused(const StatusOr<Scene>& s, const std::string& path) {
  ASSERT_FALSE(s.ok()) << path;
  EXPECT_NE(s.status().message().find(path), std::string::npos) << s.status().ToString();
}

// Refused as `code`, naming `path` and saying `what`.
void ExpectError(const StatusOr<Scene>& s, Status::Code code, const std::string& path, const std::string& what) {
  ExpectRefused(s, path);
  if (s.ok()) return;
  EXPECT_EQ(s.status().code(), code) << s.status().ToString();
  EXPECT_NE(s.status().message().find(what), std::string::npos) << s.status().ToString();
}

TEST_F(BadMeshTest, MissingAndDirectory) {
  std::string p = (dir_ / "nothere.obj").string();
  ExpectError(LoadScene(p), Status::Code::kNotFound, p, "no such file");
  ExpectError(LoadScene(dir_.string()), Status::Code::kInvalidArgument, dir_.string(), "is a directory");
}

TEST_F(BadMeshTest, GarbageAndEmpty) {
  std::string junk(4096, '\0');
  std::mt19937 rng(5);
  for (char& c : junk) c = static_cast<char>(rng());
  std::string p = Write("junk.ply", junk);
  ExpectError(LoadScene(p), Status::Code::kCorruption, p, "cannot read mesh");
  p = Write("empty.obj", "");
  ExpectRefused(LoadScene(p), p);
  p = Write("unknown.xyzzy", "hello");
  ExpectError(LoadScene(p), Status::Code::kCorruption, p, "cannot read mesh");
}

TEST_F(BadMeshTest, NoTriangles) {
  std::string p = Write("points.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\np 1\np 2\n");
  ExpectRefused(LoadScene(p), p);
  // Only degenerate faces.
  p = Write("degenerate.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\nf 1 1 2\n");
  ExpectError(LoadScene(p), Status::Code::kInvalidArgument, p, "no triangles");
}

TEST_F(BadMeshTest, DegenerateTrianglesDropped) {
  std::string p = Write("mixed.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 4\n");
  auto s = LoadScene(p);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_EQ(s->triangles.size(), 1u);
  EXPECT_EQ(s->degenerate_triangles_dropped, 1);
  ExpectUnitBounds(*s);
}

TEST_F(BadMeshTest, NonFiniteVertex) {
  // Binary PLY with a real NaN coordinate.
  std::string body =
      "ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  float v[9] = {0, 0, 0, 1, 0, 0, std::numeric_limits<float>::quiet_NaN(), 1, 0};
  body.append(reinterpret_cast<const char*>(v), sizeof(v));
  body.push_back(3);
  int idx[3] = {0, 1, 2};
  body.append(reinterpret_cast<const char*>(idx), sizeof(idx));
  std::string p = Write("nan.ply", body);
  ExpectError(LoadScene(p), Status::Code::kInvalidArgument, p, "non-finite coordinate");
  v[6] = std::numeric_limits<float>::infinity();
  std::string body2 = body;
  std::memcpy(&body2[body.find("end_header\n") + 11], v, sizeof(v));
  p = Write("inf.ply", body2);
  ExpectError(LoadScene(p), Status::Code::kInvalidArgument, p, "non-finite coordinate");
}

TEST_F(BadMeshTest, TruncatedAndOversizedPly) {
  const std::string header =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  std::string good = header + "0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n";
  ASSERT_TRUE(LoadScene(Write("good.ply", good)).ok());
  // Cut in the body: fewer vertices/faces than declared.
  std::string p = Write("cut.ply", good.substr(0, header.size() + 10));
  ExpectRefused(LoadScene(p), p);
  // Header claims a billion vertices: refused (no giant allocation, no crash).
  std::string big = good;
  big.replace(big.find("vertex 3"), 8, "vertex 1000000000");
  p = Write("big.ply", big);
  ExpectError(LoadScene(p), Status::Code::kCorruption, p, "declares more elements than");
  // Binary PLY truncated.
  auto bin = ReadFileBytes(kModels + "PLY/cube_binary.ply");
  ASSERT_TRUE(bin.ok());
  std::string b(bin->begin(), bin->end());
  p = Write("cut_binary.ply", b.substr(0, b.size() - 20));
  ExpectRefused(LoadScene(p), p);
}

// Issue 14, finding 5: assimp-testmodels' invalid/OutOfMemory.off (309
// bytes declaring 353,535,235,358 vertices) took lfbuild to a 15.8 GB peak
// and over a minute; now refused from its header, before assimp allocates.
TEST_F(BadMeshTest, OffDeclaringMoreThanItHolds) {
  const std::string oom = kModels + "invalid/OutOfMemory.off";
  auto t0 = std::chrono::steady_clock::now();
  ExpectError(LoadScene(oom), Status::Code::kCorruption, oom,
              "OFF header declares 353535235358 vertices and 6 faces, more than the 309-byte file can hold");
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 1.0);
  // The same header with the counts on the "OFF" line, and after a comment.
  std::string p = Write("big.off", "OFF 100000000 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  ExpectError(LoadScene(p), Status::Code::kCorruption, p, "declares 100000000 vertices");
  p = Write("big2.off", "# a comment\nCOFF\n# another\n50000 1 0\n0 0 0 1 1 1 1\n");
  ExpectError(LoadScene(p), Status::Code::kCorruption, p, "declares 50000 vertices and 1 faces");
  // Honest OFF files still load.
  p = Write("tri.off", "OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n");
  auto s = LoadScene(p);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  EXPECT_TRUE(LoadScene(kModels + "OFF/Cube.off").ok());
  EXPECT_TRUE(LoadScene(kModels + "OFF/Wuson.off").ok());
}

TEST_F(BadMeshTest, CorruptedCollada) {
  auto dae = ReadFileBytes(kModels + "Collada/duck.dae");
  ASSERT_TRUE(dae.ok());
  std::string d(dae->begin(), dae->end());
  std::string p = Write("cut.dae", d.substr(0, d.size() / 2));
  auto s = LoadScene(p);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), Status::Code::kCorruption) << s.status().ToString();
  EXPECT_NE(s.status().message().find(p), std::string::npos) << s.status().ToString();
}

}  // namespace
}  // namespace lf
