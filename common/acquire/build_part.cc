// Parts of a sharded build: see build_part.h.
#include "common/acquire/build_part.h"

#include <cmath>
#include <cstring>
#include <set>

#include <nlohmann/json.hpp>

#include "common/codec/model_file.h"
#include "common/geometry/patch_id.h"

namespace lf {

namespace {

constexpr char kPartName[] = "lfbuild part";
constexpr size_t kSppRecordBytes = 264;

struct Fnv {
  uint64_t h = 0xcbf29ce484222325ull;
  void Bytes(const void* p, size_t n) {
    const auto* b = static_cast<const uint8_t*>(p);
    size_t i = 0;
    for (; i + 8 <= n; i += 8) {
      uint64_t w;
      std::memcpy(&w, b + i, 8);
      h = (h ^ w) * 0x100000001b3ull;
    }
    for (; i < n; ++i) h = (h ^ b[i]) * 0x100000001b3ull;
  }
  template <typename T>
  void Vec(const std::vector<T>& v) {
    U64(v.size());
    if (!v.empty()) Bytes(v.data(), v.size() * sizeof(T));
  }
  void U64(uint64_t v) { Bytes(&v, 8); }
  void F32(float v) { Bytes(&v, 4); }
  void F64(double v) { Bytes(&v, 8); }
  void Str(const std::string& s) {
    U64(s.size());
    Bytes(s.data(), s.size());
  }
  void V3(const glm::vec3& v) { F32(v.x), F32(v.y), F32(v.z); }
  void D3(const glm::dvec3& v) { F64(v.x), F64(v.y), F64(v.z); }
};

class Out {
 public:
  void U32(uint32_t v) { for (int i = 0; i < 4; ++i) b_.push_back(static_cast<uint8_t>(v >> (8 * i))); }
  void U64(uint64_t v) { for (int i = 0; i < 8; ++i) b_.push_back(static_cast<uint8_t>(v >> (8 * i))); }
  void F64(double v) {
    uint64_t u;
    std::memcpy(&u, &v, 8);
    U64(u);
  }
  void Bytes(std::span<const uint8_t> s) { b_.insert(b_.end(), s.begin(), s.end()); }
  std::vector<uint8_t>& bytes() { return b_; }

 private:
  std::vector<uint8_t> b_;
};

class In {
 public:
  explicit In(std::span<const uint8_t> s) : s_(s) {}
  bool U32(uint32_t* v) {
    if (s_.size() - p_ < 4) return false;
    *v = 0;
    for (int i = 0; i < 4; ++i) *v |= static_cast<uint32_t>(s_[p_ + i]) << (8 * i);
    p_ += 4;
    return true;
  }
  bool U64(uint64_t* v) {
    if (s_.size() - p_ < 8) return false;
    *v = 0;
    for (int i = 0; i < 8; ++i) *v |= static_cast<uint64_t>(s_[p_ + i]) << (8 * i);
    p_ += 8;
    return true;
  }
  bool F64(double* v) {
    uint64_t u;
    if (!U64(&u)) return false;
    std::memcpy(v, &u, 8);
    return true;
  }
  size_t left() const { return s_.size() - p_; }
  std::span<const uint8_t> Rest() const { return s_.subspan(p_); }

 private:
  std::span<const uint8_t> s_;
  size_t p_ = 0;
};

// The u64 fields of SppChunkStats in record order (depth_max_error, an f64,
// follows `chunk`).
template <typename S, typename F>
void ForStatsU64Head(S& s, F&& f) {
  f(s.raw), f(s.stencil), f(s.depth), f(s.image_predictive), f(s.image_residual), f(s.image_chosen),
      f(s.image_lossy), f(s.image_av1), f(s.residual_layers);
  for (auto& c : s.coding_layers) f(c);
  f(s.chunk);
}
template <typename S, typename F>
void ForStatsU64Tail(S& s, F&& f) {
  for (auto& c : s.depth_coding_bytes) f(c);
  for (auto& c : s.depth_coding_layers) f(c);
  for (auto& c : s.depth_error_layers) f(c);
}

std::vector<uint8_t> EncodeTree(const TwoSphereTree& t) {
  Out o;
  o.U64(t.rays);
  o.U64(t.evaluated);
  o.U64(t.culled);
  o.U32(static_cast<uint32_t>(t.rgb.size()));
  for (size_t l = 0; l < t.rgb.size(); ++l) {
    o.U32(static_cast<uint32_t>(t.rgb[l].size()));
    for (uint32_t v : t.rgb[l]) o.U32(v);
    for (uint32_t v : t.child[l]) o.U32(v);
  }
  return std::move(o.bytes());
}

Status DecodeTree(std::span<const uint8_t> raw, int max_level, TwoSphereTree* t, const std::string& where) {
  In in(raw);
  uint32_t levels = 0;
  if (!in.U64(&t->rays) || !in.U64(&t->evaluated) || !in.U64(&t->culled) || !in.U32(&levels))
    return Status::Corruption(where + ": truncated tree header");
  if (levels != static_cast<uint32_t>(max_level) + 1)
    return Status::Corruption(where + ": " + std::to_string(levels) + " tree levels, the part says " +
                              std::to_string(max_level + 1));
  t->rgb.assign(levels, {});
  t->child.assign(levels, {});
  uint64_t expect = 1;  // nodes at this level: 1 at the root, 16 per refined node above
  for (uint32_t l = 0; l < levels; ++l) {
    uint32_t count = 0;
    if (!in.U32(&count)) return Status::Corruption(where + ": truncated at level " + std::to_string(l));
    if (count != expect)
      return Status::Corruption(where + ": level " + std::to_string(l) + " has " + std::to_string(count) +
                                " nodes, its parents refine " + std::to_string(expect));
    if (in.left() / 8 < count) return Status::Corruption(where + ": truncated at level " + std::to_string(l));
    auto& rgb = t->rgb[l];
    auto& child = t->child[l];
    rgb.resize(count);
    child.resize(count);
    for (auto& v : rgb) in.U32(&v);
    uint64_t refined = 0;
    for (auto& v : child) {
      in.U32(&v);
      if (v == model::kLeaf) continue;
      if (l + 1 == levels || v != 16 * refined)
        return Status::Corruption(where + ": level " + std::to_string(l) + ": bad first child " + std::to_string(v));
      ++refined;
    }
    expect = 16 * refined;
  }
  if (in.left() != 0) return Status::Corruption(where + ": " + std::to_string(in.left()) + " bytes after the tree");
  return Status::Ok();
}

std::vector<uint8_t> EncodeOwner(const SppOwnerRecord& r) {
  Out o;
  o.F64(r.depth_rms);
  o.F64(r.parallax_err2);
  ForStatsU64Head(r.stats, [&](uint64_t v) { o.U64(v); });
  o.F64(r.stats.depth_max_error);
  ForStatsU64Tail(r.stats, [&](uint64_t v) { o.U64(v); });
  o.Bytes(r.payload);
  return std::move(o.bytes());
}

Status DecodeOwner(std::span<const uint8_t> raw, SppOwnerRecord* r, const std::string& where) {
  if (raw.size() < kSppRecordBytes)
    return Status::Corruption(where + ": " + std::to_string(raw.size()) + " bytes, shorter than the " +
                              std::to_string(kSppRecordBytes) + "-byte record");
  In in(raw);
  bool ok = in.F64(&r->depth_rms) && in.F64(&r->parallax_err2);
  ForStatsU64Head(r->stats, [&](uint64_t& v) { ok = ok && in.U64(&v); });
  ok = ok && in.F64(&r->stats.depth_max_error);
  ForStatsU64Tail(r->stats, [&](uint64_t& v) { ok = ok && in.U64(&v); });
  if (!ok) return Status::Corruption(where + ": truncated record");
  for (double d : {r->depth_rms, r->parallax_err2, r->stats.depth_max_error})
    if (!std::isfinite(d) || d < 0) return Status::Corruption(where + ": a statistic is negative or not finite");
  std::span<const uint8_t> rest = in.Rest();
  if (rest.empty()) return Status::Corruption(where + ": empty model chunk");
  r->payload.assign(rest.begin(), rest.end());
  return Status::Ok();
}

}  // namespace

uint32_t BuildRoots(const std::string& command) { return command == "2sp" ? model::kTopPairs : kSppRootFaces; }

std::pair<uint32_t, uint32_t> ShardRange(uint32_t shard, uint32_t shards, uint32_t roots) {
  return {static_cast<uint32_t>(uint64_t{roots} * shard / shards),
          static_cast<uint32_t>(uint64_t{roots} * (shard + 1) / shards)};
}

std::string SceneFingerprint(const Scene& s) {
  Fnv f;
  f.U64(s.positions.size());
  for (const auto& p : s.positions) f.D3(p);
  f.Vec(s.normals);
  f.Vec(s.colors);
  f.Vec(s.uvs);
  f.Vec(s.triangles);
  f.Vec(s.triangle_material);
  f.U64(s.spheres.size());
  for (const auto& sp : s.spheres) f.D3(sp.center), f.F64(sp.radius), f.U64(sp.material);
  f.U64(s.materials.size());
  for (const auto& m : s.materials) {
    f.Str(m.name);
    f.V3(m.diffuse), f.V3(m.specular), f.F32(m.shininess), f.F32(m.reflectivity), f.U64(static_cast<uint64_t>(m.texture));
    f.F32(m.checker_scale), f.V3(m.diffuse2);
  }
  f.U64(s.textures.size());
  for (const auto& t : s.textures) f.U64(static_cast<uint64_t>(t.width)), f.U64(static_cast<uint64_t>(t.height)), f.Vec(t.rgb);
  f.U64(s.lights.size());
  for (const auto& l : s.lights) f.U64(static_cast<uint64_t>(l.kind)), f.D3(l.vector), f.V3(l.color), f.U64(l.casts_shadows);
  f.V3(s.ambient);
  f.V3(s.background);
  f.D3(s.transform.center);
  f.F64(s.transform.scale);
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(f.h));
  return hex;
}

StatusOr<std::vector<uint8_t>> EncodeBuildPart(const BuildPart& part) {
  const BuildPartInfo& in = part.info;
  const bool tsp = in.command == "2sp";
  if (!tsp && in.command != "spp") return Status::InvalidArgument("part command must be 2sp or spp, not '" + in.command + "'");
  codec::ModelWriter w(tsp ? codec::ModelKind::kTwoSphere : codec::ModelKind::kSpherePlane);
  if (tsp) {
    if (part.trees.size() != in.end - in.first)
      return Status::InvalidArgument("2sp part: " + std::to_string(part.trees.size()) + " trees for pairs [" +
                                     std::to_string(in.first) + ", " + std::to_string(in.end) + ")");
    for (size_t i = 0; i < part.trees.size(); ++i)
      LF_RETURN_IF_ERROR(w.AddChunk(0, in.first + i, EncodeTree(part.trees[i])));
  } else {
    for (const auto& r : part.owners) {
      geometry::PatchId id(r.id);
      LF_RETURN_IF_ERROR(w.AddChunk(static_cast<uint32_t>(id.level()), r.id, EncodeOwner(r)));
    }
  }
  nlohmann::json meta = {{"lfbuild_part", 1},
                         {"command", in.command},
                         {"args", in.args},
                         {"scene_fingerprint", in.scene_fingerprint},
                         {"shard", in.shard},
                         {"shards", in.shards},
                         {"first", in.first},
                         {"end", in.end},
                         {"background", {in.background.r, in.background.g, in.background.b}},
                         {"bound_spheres", in.bound_spheres},
                         {"triangles", in.triangles}};
  model::ModelHeader h;
  h.set_kind(tsp ? model::MODEL_KIND_TWO_SPHERE : model::MODEL_KIND_SPHERE_PLANE);
  h.set_name(kPartName);
  h.set_scene(in.scene);
  h.mutable_bounds()->set_center_x(in.transform.center.x);
  h.mutable_bounds()->set_center_y(in.transform.center.y);
  h.mutable_bounds()->set_center_z(in.transform.center.z);
  h.mutable_transform()->set_scale(in.transform.scale);
  h.set_max_level(static_cast<uint32_t>(in.max_level));
  h.set_build_json(meta.dump());
  std::string hb = h.SerializeAsString();
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> file,
                      w.FinishToBytes(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(hb.data()), hb.size())));
  std::vector<uint8_t> out(kBuildPartMagic, kBuildPartMagic + 8);
  out.insert(out.end(), file.begin(), file.end());
  return out;
}

StatusOr<BuildPart> DecodeBuildPart(std::vector<uint8_t> bytes, const std::string& name) {
  if (bytes.size() < 8 || std::memcmp(bytes.data(), kBuildPartMagic, 8) != 0)
    return Status::Corruption(name + ": not an lfbuild part (no LFBPART1 magic; a model file or another file?)");
  bytes.erase(bytes.begin(), bytes.begin() + 8);
  StatusOr<codec::ModelReader> rd = codec::ModelReader::FromBytes(std::move(bytes), name);
  if (!rd.ok()) return rd.status();
  const codec::ModelReader& r = *rd;
  const model::ModelHeader& h = r.header();
  if (h.name() != kPartName) return Status::Corruption(name + ": a model file, not an lfbuild part");
  BuildPart part;
  BuildPartInfo& in = part.info;
  auto bad = [&](const std::string& m) { return Status::Corruption(name + ": part metadata: " + m); };
  try {
    nlohmann::json j = nlohmann::json::parse(h.build_json());
    if (!j.is_object() || j.value("lfbuild_part", 0) != 1) return bad("not version 1");
    in.command = j.at("command").get<std::string>();
    if (in.command != "2sp" && in.command != "spp") return bad("command '" + in.command + "' is not 2sp or spp");
    const auto& args = j.at("args");
    if (!args.is_array() || args.size() > kMaxBuildPartArgs) return bad("args is not a list of at most 256 flags");
    for (const auto& a : args) in.args.push_back(a.get<std::string>());
    in.scene_fingerprint = j.at("scene_fingerprint").get<std::string>();
    in.shard = j.at("shard").get<uint32_t>();
    in.shards = j.at("shards").get<uint32_t>();
    in.first = j.at("first").get<uint32_t>();
    in.end = j.at("end").get<uint32_t>();
    const auto& bg = j.at("background");
    if (!bg.is_array() || bg.size() != 3) return bad("background is not 3 numbers");
    in.background = glm::vec3(bg[0].get<float>(), bg[1].get<float>(), bg[2].get<float>());
    in.bound_spheres = j.at("bound_spheres").get<uint32_t>();
    in.triangles = j.at("triangles").get<uint64_t>();
  } catch (const std::exception& e) {
    return bad(e.what());
  }
  if ((in.command == "2sp") != (r.kind() == codec::ModelKind::kTwoSphere)) return bad("command and container kind differ");
  if (in.shards < 1 || in.shards > kMaxBuildShards || in.shard >= in.shards)
    return bad("shard " + std::to_string(in.shard) + " of " + std::to_string(in.shards) + " is out of range");
  const uint32_t roots = BuildRoots(in.command);
  if (std::pair(in.first, in.end) != ShardRange(in.shard, in.shards, roots))
    return bad("root range [" + std::to_string(in.first) + ", " + std::to_string(in.end) + ") is not shard " +
               std::to_string(in.shard) + " of " + std::to_string(in.shards));
  in.scene = h.scene();
  in.max_level = static_cast<int>(h.max_level());
  if (in.max_level > (in.command == "2sp" ? model::kMaxTwoSphereLevel : model::kSppMaxLevel))
    return bad("max_level " + std::to_string(h.max_level()) + " is above the supported maximum");
  in.transform.center = glm::dvec3(h.bounds().center_x(), h.bounds().center_y(), h.bounds().center_z());
  in.transform.scale = h.transform().scale();
  const auto& chunks = r.chunks();
  if (in.command == "2sp") {
    if (chunks.size() != in.end - in.first)
      return Status::Corruption(name + ": " + std::to_string(chunks.size()) + " trees for pairs [" +
                                std::to_string(in.first) + ", " + std::to_string(in.end) + ")");
    part.trees.resize(chunks.size());
    for (uint32_t i = 0; i < chunks.size(); ++i) {
      std::string where = name + ": chunk " + std::to_string(i);
      if (chunks[i].level != 0 || chunks[i].key != in.first + i)
        return Status::Corruption(where + ": key " + std::to_string(chunks[i].key) + " is not pair " +
                                  std::to_string(in.first + i));
      LF_ASSIGN_OR_RETURN(std::vector<uint8_t> raw, r.ReadChunk(i));
      LF_RETURN_IF_ERROR(DecodeTree(raw, in.max_level, &part.trees[i], where + " (pair " + std::to_string(in.first + i) + ")"));
    }
  } else {
    part.owners.resize(chunks.size());
    uint64_t prev_level = 0, prev_dense = 0;
    for (uint32_t i = 0; i < chunks.size(); ++i) {
      std::string where = name + ": chunk " + std::to_string(i);
      geometry::PatchId id(chunks[i].key);
      if (!id.IsValid(kSppRootFaces) || static_cast<uint32_t>(id.level()) != chunks[i].level ||
          id.level() > in.max_level || static_cast<uint32_t>(id.face()) < in.first ||
          static_cast<uint32_t>(id.face()) >= in.end)
        return Status::Corruption(where + ": pencil id " + std::to_string(chunks[i].key) +
                                  " is not a pencil of this part's root faces and levels");
      uint64_t lv = static_cast<uint64_t>(id.level()), dense = id.Dense();
      if (i > 0 && (lv < prev_level || (lv == prev_level && dense <= prev_dense)))
        return Status::Corruption(where + ": pencils out of (level, index) order");
      prev_level = lv;
      prev_dense = dense;
      LF_ASSIGN_OR_RETURN(std::vector<uint8_t> raw, r.ReadChunk(i));
      part.owners[i].id = chunks[i].key;
      LF_RETURN_IF_ERROR(DecodeOwner(raw, &part.owners[i], where));
    }
  }
  return part;
}

Status CheckPartsBelongTogether(const std::vector<BuildPart>& parts, const std::vector<std::string>& names) {
  if (parts.empty()) return Status::InvalidArgument("no parts to merge");
  const BuildPartInfo& a = parts[0].info;
  auto join = [](const std::vector<std::string>& v) {
    std::string s;
    for (const auto& x : v) s += (s.empty() ? "" : " ") + x;
    return s;
  };
  for (size_t i = 1; i < parts.size(); ++i) {
    const BuildPartInfo& b = parts[i].info;
    std::string pair = names[0] + " and " + names[i];
    if (b.command != a.command)
      return Status::InvalidArgument(pair + " are of different commands (" + a.command + ", " + b.command + ")");
    if (b.args != a.args)
      return Status::InvalidArgument(pair + " were built with different flags ('" + join(a.args) + "' vs '" +
                                     join(b.args) + "')");
    if (b.scene_fingerprint != a.scene_fingerprint)
      return Status::InvalidArgument(pair + " are of different scenes (fingerprints " + a.scene_fingerprint + ", " +
                                     b.scene_fingerprint + ")");
    if (b.shards != a.shards)
      return Status::InvalidArgument(pair + " are of different shard counts (" + std::to_string(a.shards) + ", " +
                                     std::to_string(b.shards) + ")");
  }
  std::vector<int> seen(a.shards, -1);
  for (size_t i = 0; i < parts.size(); ++i) {
    uint32_t s = parts[i].info.shard;
    if (seen[s] >= 0)
      return Status::InvalidArgument("shard " + std::to_string(s) + "/" + std::to_string(a.shards) + " is given twice (" +
                                     names[seen[s]] + ", " + names[i] + ")");
    seen[s] = static_cast<int>(i);
  }
  std::string missing;
  size_t n_missing = 0;
  for (uint32_t s = 0; s < a.shards; ++s)
    if (seen[s] < 0 && n_missing++ < 8) missing += (missing.empty() ? "" : ", ") + std::to_string(s);
  if (n_missing)
    return Status::InvalidArgument(std::to_string(n_missing) + " of " + std::to_string(a.shards) +
                                   " shards missing (shard " + missing + (n_missing > 8 ? ", ..." : "") + ")");
  return Status::Ok();
}

}  // namespace lf
