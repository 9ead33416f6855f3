#include "common/acquire/scene.h"

#include <sys/stat.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <map>
#include <numeric>
#include <random>

#include <assimp/Importer.hpp>
#include <assimp/material.h>
#include <assimp/postprocess.h>
#include <assimp/scene.h>
#include <assimp/texture.h>

#include "common/codec/model_header.pb.h"
#include "common/render/image.h"
#include "common/util/log.h"

#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_NO_STDIO_WARNINGS
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#include <stb/stb_image.h>
#pragma GCC diagnostic pop

namespace lf {

// ---- Bounding sphere ---------------------------------------------------------
namespace {

struct Ball {
  glm::dvec3 c{0.0};
  double r2 = -1;  // squared radius; < 0 is the empty ball
  bool Contains(const glm::dvec3& p) const {
    glm::dvec3 d = p - c;
    return glm::dot(d, d) <= r2 * (1 + 1e-12) + 1e-300;
  }
};

Ball Ball2(const glm::dvec3& a, const glm::dvec3& b) {
  Ball s;
  s.c = 0.5 * (a + b);
  glm::dvec3 d = a - s.c;
  s.r2 = glm::dot(d, d);
  return s;
}

Ball Ball3(const glm::dvec3& p0, const glm::dvec3& p1, const glm::dvec3& p2) {
  glm::dvec3 a = p1 - p0, b = p2 - p0, axb = glm::cross(a, b);
  double den = 2 * glm::dot(axb, axb);
  double scale = std::max(glm::dot(a, a), glm::dot(b, b));
  if (den <= 1e-24 * scale * scale) {  // collinear: the farthest pair
    Ball s = Ball2(p0, p1), t = Ball2(p0, p2), u = Ball2(p1, p2);
    if (t.r2 > s.r2) s = t;
    if (u.r2 > s.r2) s = u;
    return s;
  }
  glm::dvec3 rel = (glm::cross(axb, a) * glm::dot(b, b) + glm::cross(b, axb) * glm::dot(a, a)) / den;
  Ball s;
  s.c = p0 + rel;
  s.r2 = glm::dot(rel, rel);
  return s;
}

Ball Ball4(const glm::dvec3& p0, const glm::dvec3& p1, const glm::dvec3& p2, const glm::dvec3& p3) {
  glm::dvec3 a = p1 - p0, b = p2 - p0, c = p3 - p0;
  double det = 2 * glm::dot(a, glm::cross(b, c));
  double scale = std::max({glm::dot(a, a), glm::dot(b, b), glm::dot(c, c)});
  if (std::abs(det) <= 1e-14 * std::pow(scale, 1.5)) {
    // Coplanar: the smallest of the 3-point balls that holds the fourth point.
    const glm::dvec3* p[4] = {&p0, &p1, &p2, &p3};
    Ball best;
    for (int skip = 0; skip < 4; ++skip) {
      const glm::dvec3* q[3];
      int k = 0;
      for (int i = 0; i < 4; ++i)
        if (i != skip) q[k++] = p[i];
      Ball s = Ball3(*q[0], *q[1], *q[2]);
      if (s.Contains(*p[skip]) && (best.r2 < 0 || s.r2 < best.r2)) best = s;
    }
    if (best.r2 >= 0) return best;
    return Ball3(p0, p1, p2);
  }
  glm::dvec3 rel = (glm::dot(a, a) * glm::cross(b, c) + glm::dot(b, b) * glm::cross(c, a) +
                    glm::dot(c, c) * glm::cross(a, b)) / det;
  Ball s;
  s.c = p0 + rel;
  s.r2 = glm::dot(rel, rel);
  return s;
}

}  // namespace

BoundingSphere MinimumBoundingSphere(std::span<const glm::dvec3> input) {
  BoundingSphere out;
  if (input.empty()) return out;
  std::vector<glm::dvec3> p(input.begin(), input.end());
  std::mt19937_64 rng(0x5eed);
  std::shuffle(p.begin(), p.end(), rng);
  const size_t n = p.size();
  Ball s;
  s.c = p[0];
  s.r2 = 0;
  for (size_t i = 1; i < n; ++i) {
    if (s.Contains(p[i])) continue;
    s.c = p[i];
    s.r2 = 0;
    for (size_t j = 0; j < i; ++j) {
      if (s.Contains(p[j])) continue;
      s = Ball2(p[i], p[j]);
      for (size_t k = 0; k < j; ++k) {
        if (s.Contains(p[k])) continue;
        s = Ball3(p[i], p[j], p[k]);
        for (size_t l = 0; l < k; ++l) {
          if (s.Contains(p[l])) continue;
          s = Ball4(p[i], p[j], p[k], p[l]);
        }
      }
    }
  }
  out.center = s.c;
  double r2 = 0;
  for (const auto& q : p) r2 = std::max(r2, glm::dot(q - s.c, q - s.c));
  out.radius = std::sqrt(r2);
  return out;
}

// ---- Textures ----------------------------------------------------------------

glm::vec3 Texture::Sample(float u, float v) const {
  if (width <= 0 || height <= 0) return glm::vec3(1.0f);
  if (!std::isfinite(u) || !std::isfinite(v)) return glm::vec3(rgb[0], rgb[1], rgb[2]);
  float x = u * width - 0.5f, y = (1.0f - v) * height - 0.5f;
  float fx = std::floor(x), fy = std::floor(y);
  float ax = x - fx, ay = y - fy;
  auto wrap = [](long long i, int n) { long long m = i % n; return static_cast<int>(m < 0 ? m + n : m); };
  int x0 = wrap(static_cast<long long>(fx), width), x1 = wrap(static_cast<long long>(fx) + 1, width);
  int y0 = wrap(static_cast<long long>(fy), height), y1 = wrap(static_cast<long long>(fy) + 1, height);
  auto px = [&](int xx, int yy) {
    const float* p = &rgb[3 * (static_cast<size_t>(yy) * width + xx)];
    return glm::vec3(p[0], p[1], p[2]);
  };
  return (1 - ay) * ((1 - ax) * px(x0, y0) + ax * px(x1, y0)) + ay * ((1 - ax) * px(x0, y1) + ax * px(x1, y1));
}

// ---- Normalisation -------------------------------------------------------------

Status NormalizeToUnitSphere(Scene* scene) {
  if (scene->positions.empty() && scene->spheres.empty())
    return Status::InvalidArgument(scene->name + ": scene has no geometry");
  // Points: every vertex, plus a dense Fibonacci sampling of each analytic
  // sphere; the radius is then made exact over vertices and spheres.
  std::vector<glm::dvec3> pts(scene->positions);
  constexpr int kSpherePoints = 2000;
  for (const auto& s : scene->spheres) {
    for (int i = 0; i < kSpherePoints; ++i) {
      double z = 1 - (2 * i + 1.0) / kSpherePoints;
      double rr = std::sqrt(std::max(0.0, 1 - z * z));
      double phi = i * 2.39996322972865332;  // golden angle
      pts.push_back(s.center + s.radius * glm::dvec3(rr * std::cos(phi), z, rr * std::sin(phi)));
    }
  }
  BoundingSphere b = MinimumBoundingSphere(pts);
  double r = b.radius;
  for (const auto& s : scene->spheres) r = std::max(r, glm::length(s.center - b.center) + s.radius);
  if (!(r > 0) || !std::isfinite(r))
    return Status::InvalidArgument(scene->name + ": scene geometry has zero or non-finite extent");
  double scale = 1.0 / r;
  for (auto& p : scene->positions) p = scale * (p - b.center);
  for (auto& s : scene->spheres) {
    s.center = scale * (s.center - b.center);
    s.radius *= scale;
  }
  // Compose with the existing transform: unit = scale * (old_unit - c)
  //   = scale * old.scale * (model - (old.center + c / old.scale)).
  SceneTransform t;
  t.center = scene->transform.center + b.center / scene->transform.scale;
  t.scale = scene->transform.scale * scale;
  scene->transform = t;
  double r2 = 0;
  for (const auto& p : scene->positions) r2 = std::max(r2, glm::dot(p, p));
  double rad = std::sqrt(r2);
  for (const auto& s : scene->spheres) rad = std::max(rad, glm::length(s.center) + s.radius);
  scene->bounds.center = glm::dvec3(0.0);
  scene->bounds.radius = rad;
  return Status::Ok();
}

std::vector<Light> DefaultLights() {
  std::vector<Light> l(2);
  l[0].kind = Light::Kind::kDirectional;
  l[0].vector = glm::normalize(glm::dvec3(0.5, 1.0, 0.7));
  l[0].color = glm::vec3(0.85f);
  l[0].casts_shadows = true;
  l[1].kind = Light::Kind::kDirectional;
  l[1].vector = glm::normalize(glm::dvec3(-0.7, 0.3, -0.6));
  l[1].color = glm::vec3(0.3f, 0.32f, 0.38f);
  l[1].casts_shadows = false;
  return l;
}

// ---- Mesh loading ---------------------------------------------------------------
namespace {

bool FileExists(const std::string& path, bool* is_dir) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return false;
  *is_dir = S_ISDIR(st.st_mode);
  return true;
}

std::string DirName(const std::string& path) {
  size_t s = path.find_last_of('/');
  return s == std::string::npos ? "." : path.substr(0, s);
}

// Decodes an 8-bit image (PNG, JPG, TGA, BMP, ...) to a linear texture.
bool DecodeTexture(const uint8_t* data, int size, Texture* out, std::string* error) {
  int w = 0, h = 0, comp = 0;
  stbi_uc* px = stbi_load_from_memory(data, size, &w, &h, &comp, 3);
  if (!px) {
    *error = stbi_failure_reason() ? stbi_failure_reason() : "unknown image format";
    return false;
  }
  out->width = w;
  out->height = h;
  out->rgb.resize(static_cast<size_t>(w) * h * 3);
  float table[256];
  for (int i = 0; i < 256; ++i) table[i] = SrgbToLinear(i / 255.0f);
  for (size_t i = 0; i < out->rgb.size(); ++i) out->rgb[i] = table[px[i]];
  stbi_image_free(px);
  return true;
}

int LoadMaterialTexture(const std::string& model_path, const aiScene* ai, const aiMaterial* mat,
                        std::map<std::string, int>* cache, std::vector<Texture>* textures) {
  aiString tex_path;
  if (mat->GetTexture(aiTextureType_BASE_COLOR, 0, &tex_path) != AI_SUCCESS &&
      mat->GetTexture(aiTextureType_DIFFUSE, 0, &tex_path) != AI_SUCCESS)
    return -1;
  std::string key = tex_path.C_Str();
  if (auto it = cache->find(key); it != cache->end()) return it->second;
  Texture tex;
  std::string error;
  bool ok = false;
  if (const aiTexture* emb = ai->GetEmbeddedTexture(tex_path.C_Str())) {
    if (emb->mHeight == 0) {
      ok = DecodeTexture(reinterpret_cast<const uint8_t*>(emb->pcData), static_cast<int>(emb->mWidth), &tex, &error);
    } else {
      tex.width = static_cast<int>(emb->mWidth);
      tex.height = static_cast<int>(emb->mHeight);
      tex.rgb.resize(static_cast<size_t>(tex.width) * tex.height * 3);
      for (size_t i = 0; i < static_cast<size_t>(tex.width) * tex.height; ++i) {
        tex.rgb[3 * i] = SrgbToLinear(emb->pcData[i].r / 255.0f);
        tex.rgb[3 * i + 1] = SrgbToLinear(emb->pcData[i].g / 255.0f);
        tex.rgb[3 * i + 2] = SrgbToLinear(emb->pcData[i].b / 255.0f);
      }
      ok = true;
    }
  } else {
    std::string rel = key;
    std::replace(rel.begin(), rel.end(), '\\', '/');
    if (rel.rfind("file://", 0) == 0) rel = rel.substr(7);
    std::vector<std::string> candidates;
    candidates.push_back(!rel.empty() && rel[0] == '/' ? rel : DirName(model_path) + "/" + rel);
    size_t slash = rel.find_last_of('/');
    if (slash != std::string::npos) candidates.push_back(DirName(model_path) + "/" + rel.substr(slash + 1));
    error = "file not found";
    for (const auto& c : candidates) {
      bool is_dir = false;
      if (!FileExists(c, &is_dir) || is_dir) continue;
      FILE* f = std::fopen(c.c_str(), "rb");
      if (!f) continue;
      std::vector<uint8_t> bytes;
      uint8_t buf[65536];
      size_t got;
      while ((got = std::fread(buf, 1, sizeof(buf), f)) > 0) bytes.insert(bytes.end(), buf, buf + got);
      std::fclose(f);
      ok = DecodeTexture(bytes.data(), static_cast<int>(bytes.size()), &tex, &error);
      break;
    }
  }
  int index = -1;
  if (ok) {
    index = static_cast<int>(textures->size());
    textures->push_back(std::move(tex));
  } else {
    log::Warn("texture_skipped", {{"model", model_path}, {"texture", key}, {"reason", error}});
  }
  (*cache)[key] = index;
  return index;
}

Material ConvertMaterial(const aiMaterial* m) {
  Material out;
  aiString name;
  if (m->Get(AI_MATKEY_NAME, name) == AI_SUCCESS) out.name = name.C_Str();
  aiColor4D c;
  if (aiGetMaterialColor(m, AI_MATKEY_BASE_COLOR, &c) == AI_SUCCESS ||
      aiGetMaterialColor(m, AI_MATKEY_COLOR_DIFFUSE, &c) == AI_SUCCESS)
    out.diffuse = glm::clamp(glm::vec3(c.r, c.g, c.b), 0.0f, 1.0f);
  if (aiGetMaterialColor(m, AI_MATKEY_COLOR_SPECULAR, &c) == AI_SUCCESS)
    out.specular = glm::clamp(glm::vec3(c.r, c.g, c.b), 0.0f, 0.5f);
  float shin = 0;
  if (aiGetMaterialFloat(m, AI_MATKEY_SHININESS, &shin) == AI_SUCCESS && shin > 1)
    out.shininess = std::min(shin, 512.0f);
  else if (glm::length(out.specular) > 0)
    out.shininess = 32.0f;
  return out;
}

// The first `max_bytes` of a mesh file (fewer if it is shorter) and the
// file's size, for the header checks below.
struct FileHead {
  std::string bytes;
  long long file_size = 0;
};
StatusOr<FileHead> ReadFileHead(const std::string& path, size_t max_bytes) {
  FILE* f = std::fopen(path.c_str(), "rb");
  if (!f) return Status::IOError(path + ": cannot open");
  FileHead h;
  h.bytes.resize(max_bytes);
  h.bytes.resize(std::fread(h.bytes.data(), 1, h.bytes.size(), f));
  std::fseek(f, 0, SEEK_END);
  h.file_size = std::ftell(f);
  std::fclose(f);
  return h;
}

// PLY headers declare element counts that assimp allocates up front. Refuse a
// header whose counts cannot fit in the file (each property of each element
// takes at least 1 byte in binary, 2 in ASCII: a digit and a separator).
Status CheckPlyHeader(const std::string& path) {
  LF_ASSIGN_OR_RETURN(FileHead fh, ReadFileHead(path, 65536));
  const std::string& head = fh.bytes;
  const long long file_size = fh.file_size;
  if (head.rfind("ply", 0) != 0) return Status::Ok();
  size_t end = head.find("end_header");
  if (end == std::string::npos) return Status::Ok();  // let assimp report it
  bool ascii = head.find("format ascii") != std::string::npos;
  long double need = 0;
  long long count = 0;
  int props = 0;
  std::string name;
  auto flush = [&] { need += static_cast<long double>(count) * std::max(props, 1) * (ascii ? 2 : 1); };
  size_t pos = 0;
  while (pos < end) {
    size_t nl = head.find('\n', pos);
    if (nl == std::string::npos || nl > end) nl = end;
    std::string line = head.substr(pos, nl - pos);
    pos = nl + 1;
    if (line.rfind("element ", 0) == 0) {
      flush();
      char buf[64] = {0};
      long long n = 0;
      if (std::sscanf(line.c_str(), "element %63s %lld", buf, &n) == 2) {
        if (n < 0) return Status::Corruption(path + ": PLY element '" + buf + "' has a negative count");
        count = n;
        name = buf;
      }
      props = 0;
    } else if (line.rfind("property ", 0) == 0) {
      ++props;
    }
  }
  flush();
  if (need > static_cast<long double>(file_size))
    return Status::Corruption(path + ": PLY header declares more elements than the " + std::to_string(file_size) +
                              "-byte file can hold (truncated or corrupt)");
  return Status::Ok();
}

// OFF headers ("[ST][C][N][4][n]OFF", then vertex, face and edge counts,
// maybe on the same line) are taken at their word too: assimp reserves the
// vertex count before reading a vertex (a 309-byte file declaring 353 billion
// vertices reached a 15.8 GB peak). Refuse counts the file cannot hold: each
// vertex takes at least 4 bytes (two coordinates and separators at the very
// least), each face at least 2.
Status CheckOffHeader(const std::string& path) {
  std::string ext;
  if (size_t dot = path.find_last_of('.'); dot != std::string::npos) ext = path.substr(dot + 1);
  for (char& ch : ext) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  if (ext != "off") return Status::Ok();
  LF_ASSIGN_OR_RETURN(FileHead fh, ReadFileHead(path, 4096));
  const std::string& head = fh.bytes;
  const long long file_size = fh.file_size;
  // Tokens of the header, comments (#...) skipped.
  std::vector<std::string> tokens;
  size_t i = 0;
  while (i < head.size() && tokens.size() < 5) {
    char c = head[i];
    if (c == '#') {
      while (i < head.size() && head[i] != '\n') ++i;
      continue;
    }
    if (std::isspace(static_cast<unsigned char>(c))) {
      ++i;
      continue;
    }
    size_t j = i;
    while (j < head.size() && !std::isspace(static_cast<unsigned char>(head[j])) && head[j] != '#') ++j;
    tokens.push_back(head.substr(i, j - i));
    i = j;
  }
  if (tokens.empty() || tokens[0].size() < 3 || tokens[0].compare(tokens[0].size() - 3, 3, "OFF") != 0) {
    return Status::Ok();  // not an OFF header: assimp says what it is
  }
  size_t first = 1;
  if (tokens[0].find('n') != std::string::npos) ++first;  // nOFF: a dimension comes first
  if (tokens.size() < first + 2) return Status::Ok();
  auto count = [](const std::string& t, long double* out) {
    if (t.empty() || t.find_first_not_of("0123456789") != std::string::npos) return false;
    *out = std::strtold(t.c_str(), nullptr);
    return true;
  };
  long double vertices = 0, faces = 0;
  if (!count(tokens[first], &vertices) || !count(tokens[first + 1], &faces)) return Status::Ok();
  if (vertices * 4 + faces * 2 > static_cast<long double>(file_size)) {
    char what[128];
    std::snprintf(what, sizeof what, "%.0Lf vertices and %.0Lf faces", vertices, faces);
    return Status::Corruption(path + ": OFF header declares " + what + ", more than the " +
                              std::to_string(file_size) + "-byte file can hold (truncated or corrupt)");
  }
  return Status::Ok();
}


// Reads `path` with assimp: headers checked first (a file that declares more
// than it holds is refused before the importer allocates), non-finite
// coordinates refused before post-processing (joining vertices would merge
// NaNs away). The scene belongs to `importer`.
StatusOr<const aiScene*> ImportMesh(const std::string& path, Assimp::Importer* importer) {
  LF_RETURN_IF_ERROR(CheckPlyHeader(path));
  LF_RETURN_IF_ERROR(CheckOffHeader(path));
  importer->SetPropertyInteger(AI_CONFIG_PP_SBP_REMOVE, aiPrimitiveType_POINT | aiPrimitiveType_LINE);
  const unsigned flags = aiProcess_Triangulate | aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices |
                         aiProcess_GenSmoothNormals | aiProcess_SortByPType | aiProcess_ValidateDataStructure;
  const aiScene* ai = importer->ReadFile(path, 0);
  if (!ai) return Status::Corruption(path + ": cannot read mesh: " + importer->GetErrorString());
  if (ai->mFlags & AI_SCENE_FLAGS_INCOMPLETE)
    return Status::Corruption(path + ": mesh file is incomplete (assimp flagged the scene as incomplete)");
  for (unsigned mi = 0; mi < ai->mNumMeshes; ++mi) {
    const aiMesh* m = ai->mMeshes[mi];
    for (unsigned v = 0; v < m->mNumVertices; ++v) {
      const aiVector3D& p = m->mVertices[v];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
        return Status::InvalidArgument(path + ": vertex " + std::to_string(v) + " of mesh " + std::to_string(mi) +
                                       " has a non-finite coordinate");
    }
  }
  ai = importer->ApplyPostProcessing(flags);
  if (!ai) return Status::Corruption(path + ": cannot process mesh: " + importer->GetErrorString());
  return ai;
}

// Appends the triangle meshes of `ai` (vertices, normals, colours, uvs,
// triangles with their materials); degenerate triangles are counted and dropped.
Status AppendMeshes(const std::string& path, const aiScene* ai, Scene* out) {
  Scene& scene = *out;
  bool any_colors = false, any_uvs = false;
  for (unsigned mi = 0; mi < ai->mNumMeshes; ++mi) {
    const aiMesh* m = ai->mMeshes[mi];
    any_colors |= m->HasVertexColors(0);
    any_uvs |= m->HasTextureCoords(0);
  }
  for (unsigned mi = 0; mi < ai->mNumMeshes; ++mi) {
    const aiMesh* m = ai->mMeshes[mi];
    if (!(m->mPrimitiveTypes & aiPrimitiveType_TRIANGLE)) continue;
    const uint32_t base = static_cast<uint32_t>(scene.positions.size());
    for (unsigned v = 0; v < m->mNumVertices; ++v) {
      const aiVector3D& p = m->mVertices[v];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z))
        return Status::InvalidArgument(path + ": vertex " + std::to_string(v) + " of mesh " + std::to_string(mi) +
                                       " has a non-finite coordinate");
      scene.positions.emplace_back(p.x, p.y, p.z);
      glm::vec3 n(0.0f);
      if (m->HasNormals()) {
        n = glm::vec3(m->mNormals[v].x, m->mNormals[v].y, m->mNormals[v].z);
        float len = glm::length(n);
        n = (std::isfinite(len) && len > 0) ? n / len : glm::vec3(0.0f);
      }
      scene.normals.push_back(n);
      if (any_colors) {
        glm::vec3 c(1.0f);
        if (m->HasVertexColors(0)) c = glm::clamp(glm::vec3(m->mColors[0][v].r, m->mColors[0][v].g, m->mColors[0][v].b), 0.0f, 1.0f);
        scene.colors.push_back(c);
      }
      if (any_uvs) {
        glm::vec2 uv(0.0f);
        if (m->HasTextureCoords(0)) uv = glm::vec2(m->mTextureCoords[0][v].x, m->mTextureCoords[0][v].y);
        scene.uvs.push_back(uv);
      }
    }
    uint32_t mat = std::min<uint32_t>(m->mMaterialIndex, static_cast<uint32_t>(scene.materials.size() - 1));
    for (unsigned f = 0; f < m->mNumFaces; ++f) {
      const aiFace& face = m->mFaces[f];
      if (face.mNumIndices != 3) continue;
      if (face.mIndices[0] >= m->mNumVertices || face.mIndices[1] >= m->mNumVertices ||
          face.mIndices[2] >= m->mNumVertices)
        return Status::Corruption(path + ": face " + std::to_string(f) + " of mesh " + std::to_string(mi) +
                                  " indexes a vertex out of range");
      glm::uvec3 t(base + face.mIndices[0], base + face.mIndices[1], base + face.mIndices[2]);
      glm::dvec3 e = glm::cross(scene.positions[t.y] - scene.positions[t.x], scene.positions[t.z] - scene.positions[t.x]);
      if (!(glm::dot(e, e) > 0)) {
        ++scene.degenerate_triangles_dropped;
        continue;
      }
      scene.triangles.push_back(t);
      scene.triangle_material.push_back(mat);
    }
    ++scene.meshes;
  }
  return Status::Ok();
}

// Keep only referenced vertices' extent: unreferenced vertices would loosen
// the bounds, so compact the vertex arrays to those used by triangles.
void CompactVertices(Scene* out) {
  Scene& scene = *out;
  std::vector<uint32_t> remap(scene.positions.size(), UINT32_MAX);
  uint32_t next = 0;
  for (auto& t : scene.triangles)
    for (int k = 0; k < 3; ++k) {
      uint32_t& r = remap[t[k]];
      if (r == UINT32_MAX) r = next++;
    }
  if (next != scene.positions.size()) {
    auto compact = [&](auto& v) {
      if (v.empty()) return;
      std::remove_reference_t<decltype(v)> out(next);
      for (size_t i = 0; i < remap.size(); ++i)
        if (remap[i] != UINT32_MAX) out[remap[i]] = v[i];
      v.swap(out);
    };
    compact(scene.positions);
    compact(scene.normals);
    compact(scene.colors);
    compact(scene.uvs);
  }
  for (auto& t : scene.triangles) t = glm::uvec3(remap[t.x], remap[t.y], remap[t.z]);
}

// Vertices with no usable normal get the area-weighted face normal.
void FillMissingNormals(Scene* out) {
  Scene& scene = *out;
  std::vector<glm::dvec3> acc(scene.positions.size(), glm::dvec3(0.0));
  bool need = false;
  for (const auto& n : scene.normals) need |= (n == glm::vec3(0.0f));
  if (need) {
    for (auto& t : scene.triangles) {
      glm::dvec3 e = glm::cross(scene.positions[t.y] - scene.positions[t.x], scene.positions[t.z] - scene.positions[t.x]);
      for (int k = 0; k < 3; ++k) acc[t[k]] += e;
    }
    for (size_t i = 0; i < scene.normals.size(); ++i)
      if (scene.normals[i] == glm::vec3(0.0f) && glm::length(acc[i]) > 0)
        scene.normals[i] = glm::vec3(glm::normalize(acc[i]));
  }
}

}  // namespace

StatusOr<Scene> LoadMeshScene(const std::string& path) {
  bool is_dir = false;
  if (!FileExists(path, &is_dir))
    return Status::NotFound(path + ": no such file or built-in scene (see 'lfbuild --list-scenes')");
  if (is_dir) return Status::InvalidArgument(path + ": is a directory, not a mesh file");
  Assimp::Importer importer;
  LF_ASSIGN_OR_RETURN(const aiScene* ai, ImportMesh(path, &importer));

  Scene scene;
  scene.name = path;
  {
    size_t dot = path.find_last_of('.');
    scene.source = dot == std::string::npos ? "mesh" : path.substr(dot + 1);
    for (char& ch : scene.source) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  }
  std::map<std::string, int> tex_cache;
  for (unsigned i = 0; i < ai->mNumMaterials; ++i) {
    Material m = ConvertMaterial(ai->mMaterials[i]);
    m.texture = LoadMaterialTexture(path, ai, ai->mMaterials[i], &tex_cache, &scene.textures);
    scene.materials.push_back(m);
  }
  if (scene.materials.empty()) scene.materials.push_back(Material{});
  LF_RETURN_IF_ERROR(AppendMeshes(path, ai, &scene));
  if (scene.triangles.empty())
    return Status::InvalidArgument(path + ": mesh has no triangles (" + std::to_string(ai->mNumMeshes) + " meshes, " +
                                   std::to_string(scene.degenerate_triangles_dropped) + " degenerate faces dropped)");
  CompactVertices(&scene);
  FillMissingNormals(&scene);
  LF_RETURN_IF_ERROR(NormalizeToUnitSphere(&scene));
  scene.lights = DefaultLights();
  scene.ambient = glm::vec3(0.12f);
  scene.background = glm::vec3(0.05f, 0.06f, 0.08f);
  return scene;
}

StatusOr<Scene> LoadScene(const std::string& name_or_path) {
  if (IsBuiltinScene(name_or_path)) return MakeBuiltinScene(name_or_path);
  return LoadMeshScene(name_or_path);
}

void SetModelTransform(const SceneTransform& tf, model::ModelHeader* header) {
  header->mutable_bounds()->set_center_x(tf.center.x);
  header->mutable_bounds()->set_center_y(tf.center.y);
  header->mutable_bounds()->set_center_z(tf.center.z);
  header->mutable_bounds()->set_radius(tf.scale > 0 ? 1.0 / tf.scale : 0.0);
  header->mutable_transform()->set_scale(tf.scale);
  header->mutable_transform()->set_translation_x(-tf.scale * tf.center.x);
  header->mutable_transform()->set_translation_y(-tf.scale * tf.center.y);
  header->mutable_transform()->set_translation_z(-tf.scale * tf.center.z);
}

}  // namespace lf
