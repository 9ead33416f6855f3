#include "tests/fuzz/fuzz_seeds.h"

#include <cmath>
#include <cstdlib>
#include <map>

#include <glm/glm.hpp>

#include "common/model/two_sphere_rans.h"
#include "common/util/checksum.h"
#include "protocol/framing.h"

namespace lf::fuzz {
namespace {

[[noreturn]] void Die(const Status& s, const char* what) {
  std::fprintf(stderr, "fuzz seeds: %s: %s\n", what, s.ToString().c_str());
  std::abort();
}
template <typename T>
T Must(StatusOr<T> v, const char* what) {
  if (!v.ok()) Die(v.status(), what);
  return std::move(v).value();
}
void Must(const Status& s, const char* what) {
  if (!s.ok()) Die(s, what);
}

uint32_t Colour(uint64_t k) {
  return model::PackRgb(static_cast<uint8_t>(40 + (k * 7) % 150), static_cast<uint8_t>(90 + (k * 3) % 100),
                        static_cast<uint8_t>(200 - (k * 5) % 120));
}

Bytes Finish(codec::ModelWriter& w, const codec::ModelHeader& h) {
  std::string hb = h.SerializeAsString();
  return Must(w.FinishToBytes(AsSpan(hb)), "model file");
}

// ---- SPP ----------------------------------------------------------------------

model::SppPencil MakePencil(geometry::PatchId id, int layers, bool depth) {
  model::SppPencil p;
  p.id = id;
  model::SppFrame& f = p.frame;
  f.dir = model::SppDirection(id);
  glm::dvec3 up = std::abs(f.dir.z) < 0.9 ? glm::dvec3(0, 0, 1) : glm::dvec3(1, 0, 0);
  f.axis_s = glm::normalize(glm::cross(up, f.dir));
  f.axis_t = glm::cross(f.dir, f.axis_s);
  f.width = f.height = 8;
  f.texel = 2.0 / 8;
  f.s0 = f.t0 = -1;
  const size_t n = f.texels();
  for (int li = 0; li < layers; ++li) {
    model::SppLayer l;
    l.z_start = 1.0 - 0.5 * li;
    l.fit = {0.1 * li, 0.01, -0.02};
    l.rgb.assign(3 * n, 0);
    l.stencil.assign(n, 0);
    if (depth) l.depth.assign(n, INFINITY);
    for (uint32_t j = 0; j < f.height; ++j)
      for (uint32_t i = 0; i < f.width; ++i) {
        double s = f.s0 + (i + 0.5) * f.texel, t = f.t0 + (j + 0.5) * f.texel;
        glm::dvec3 x = s * f.axis_s + t * f.axis_t;
        if (s * s + t * t > 0.7) continue;  // a disc: the silhouette
        size_t k = j * f.width + i;
        l.stencil[k] = 1;
        l.rgb[3 * k + 0] = static_cast<uint8_t>(128 + 100 * x.x);
        l.rgb[3 * k + 1] = static_cast<uint8_t>(128 + 100 * x.y);
        l.rgb[3 * k + 2] = static_cast<uint8_t>(128 + 100 * x.z + 10 * li);
        if (depth) l.depth[k] = static_cast<float>(std::sqrt(1.0 - (s * s + t * t)) * 0.8);
      }
    p.layers.push_back(std::move(l));
  }
  return p;
}

Bytes MakeSppFile(int variant) {
  const bool depth = variant != 4;
  const int layers = variant == 4 ? 2 : 1;
  const model::SppPlane plane = variant == 4 ? model::SppPlane::kMulti : model::SppPlane::kDepth;
  const int quality = variant == 1 ? 60 : 0, max_error = variant == 2 ? 2 : 0;
  const double target = variant == 3 || variant == 6 ? 30 : 0;
  const double depth_error = variant == 5 ? 2 : (variant == 6 ? model::kSppDepthAuto : 0);
  const bool warp = variant != 1;
  // variant 4 stores no depth: the centre plane with two layers of z_start.
  const bool has_depth = variant == 4 ? false : depth;
  model::SppParams params;
  params.set_format_version(model::kSppChunkVersion);
  params.set_resolution(8);
  params.set_plane(variant == 4 ? model::SPP_PLANE_CENTER : static_cast<model::SppPlaneMode>(plane));
  params.set_layers(static_cast<uint32_t>(layers));
  params.set_max_level(1);
  params.set_warp_residual(warp);
  params.set_quality(static_cast<uint32_t>(quality));
  params.set_max_error(static_cast<uint32_t>(max_error));
  params.set_target_psnr(target);
  params.set_depth_error_texels(depth_error);
  codec::ModelWriter w(codec::ModelKind::kSpherePlane);
  const geometry::PatchId root = geometry::PatchId::FromFace(variant % 20);
  model::SppPencil rp = MakePencil(root, layers, has_depth);
  Bytes rc = Must(model::EncodeSppChunk(rp, nullptr, has_depth, warp, 3, nullptr, quality, max_error, target,
                                        depth_error),
                  "SPP root chunk");
  // Children are coded against the parent as the decoder sees it.
  model::SppPencil decoded_root =
      Must(model::DecodeSppChunk(rc, root, static_cast<uint32_t>(layers), has_depth, 10, nullptr), "SPP root decode");
  Must(w.AddChunk(0, root.id(), rc, 3), "SPP add root");
  for (int slot = 1; slot <= 3; ++slot) {
    geometry::PatchId c = root.Child(slot);
    model::SppPencil cp = MakePencil(c, layers, has_depth);
    Bytes cc = Must(model::EncodeSppChunk(cp, &decoded_root, has_depth, warp, 3, nullptr, quality, max_error, target,
                                          depth_error),
                    "SPP child chunk");
    Must(w.AddChunk(1, c.id(), cc, 3), "SPP add child");
  }
  codec::ModelHeader h;
  h.set_kind(model::MODEL_KIND_SPHERE_PLANE);
  h.set_name("fuzz-spp-" + std::to_string(variant));
  h.set_max_level(1);
  h.add_nodes_per_level(1);
  h.add_nodes_per_level(3);
  h.set_params(params.SerializeAsString());
  return Finish(w, h);
}

// ---- 2SP ----------------------------------------------------------------------

model::TwoSphereModel MakeTwoSphere() {
  using model::kLeaf;
  using model::kTopPairs;
  model::TwoSphereModel m;
  m.params.set_format_version(model::kTwoSphereFormatVersion);
  m.params.set_max_level(2);
  m.params.set_background_rgb(0x102030);
  m.levels.resize(3);
  for (auto& L : m.levels) {
    L.pair_start.assign(kTopPairs + 1, 0);
    L.pair_held.assign(kTopPairs, 1);
  }
  auto& l0 = m.levels[0];
  auto& l1 = m.levels[1];
  auto& l2 = m.levels[2];
  for (uint32_t p = 0; p < kTopPairs; ++p) {
    l0.pair_start[p] = p;
    l0.rgb.push_back(Colour(p));
    l0.child.push_back(kLeaf);
  }
  l0.pair_start[kTopPairs] = kTopPairs;
  for (uint32_t p = 0; p < kTopPairs; ++p) {
    l1.pair_start[p] = l1.rgb.size();
    l2.pair_start[p] = l2.rgb.size();
    if (p % 300 != 7) continue;  // 12 refined pairs
    l0.child[p] = static_cast<uint32_t>(l1.rgb.size());
    for (uint32_t c = 0; c < model::kChildren; ++c) {
      const bool refine = c == 0 || (p % 600 == 7 && c == 5);
      l1.child.push_back(refine ? static_cast<uint32_t>(l2.rgb.size()) : kLeaf);
      l1.rgb.push_back(Colour(p * 16 + c));
      if (refine)
        for (uint32_t g = 0; g < model::kChildren; ++g) {
          l2.rgb.push_back(Colour(p * 256 + c * 16 + g));
          l2.child.push_back(kLeaf);
        }
    }
  }
  l1.pair_start[kTopPairs] = l1.rgb.size();
  l2.pair_start[kTopPairs] = l2.rgb.size();
  return m;
}

Bytes MakeTwoSphereFile(uint32_t codebook, uint32_t coding) {
  model::TwoSphereModel m = TinyTwoSphereModel();
  m.params.set_format_version(coding);
  model::TwoSphereEncodeOptions eo;
  eo.codebook_size = codebook;
  eo.chunk_coding = coding;
  eo.threads = 1;
  eo.zstd_level = 3;
  eo.target_chunk_raw_bytes = 2048;  // several chunks per level
  model::TwoSphereEncoded enc = Must(model::EncodeTwoSphere(m, eo), "2SP encode");
  codec::ModelWriter w(codec::ModelKind::kTwoSphere);
  for (const auto& c : enc.chunks) Must(w.AddChunk(c.level, c.key(), c.payload, 3), "2SP add chunk");
  codec::ModelHeader h;
  h.set_kind(model::MODEL_KIND_TWO_SPHERE);
  h.set_name("fuzz-2sp");
  h.set_max_level(m.params.max_level());
  for (uint64_t n : m.NodesPerLevel()) h.add_nodes_per_level(n);
  if (enc.has_codebook) {
    m.params.set_block_codebook(0);
    *h.add_codebooks() = enc.codebook;
  } else {
    m.params.set_block_codebook(-1);
  }
  h.set_params(m.params.SerializeAsString());
  return Finish(w, h);
}

uint32_t U32At(const std::vector<uint8_t>& b, size_t at) {
  return b[at] | (b[at + 1] << 8) | (b[at + 2] << 16) | (uint32_t{b[at + 3]} << 24);
}

// A coding-3 level >= 1 payload with every non-empty stream re-coded as method 3.
std::vector<uint8_t> ForceContextStreams(const std::vector<uint8_t>& p, uint32_t codebook) {
  using model::StreamRole;
  const uint32_t G = U32At(p, model::kOffGroupCount), V = U32At(p, model::kOffVqCount), E = G - V;
  const uint64_t counts[7] = {G, V, E, E, 16ull * E, 16ull * E, 16ull * E};
  const uint32_t alphabets[7] = {2, std::max<uint32_t>(codebook, 1), 256, 256, 256, 256, 256};
  const StreamRole roles[7] = {StreamRole::kKinds,  StreamRole::kCodewords, StreamRole::kMaskLow, StreamRole::kMaskHigh,
                               StreamRole::kGDeltas, StreamRole::kRGDeltas,  StreamRole::kBGDeltas};
  std::vector<uint16_t> sym[7];
  std::vector<uint8_t> out(p.begin(), p.begin() + model::kChunkHeaderSize);
  size_t at = model::kChunkHeaderSize;
  for (int k = 0; k < 7; ++k) {
    const uint32_t len = U32At(p, at);
    model::StreamContext c{roles[k], {}, {}};
    if (k == 3) c.side = sym[2];
    if (k == 5 || k == 6) c.side = sym[4];
    if (k == 6) c.side2 = sym[5];
    sym[k].resize(counts[k]);
    Must(model::DecodeStream(std::span<const uint8_t>(p).subspan(at + 4, len), alphabets[k], sym[k], "seed", &c),
         "2SP seed stream");
    at += 4 + len;
    std::vector<uint8_t> st;
    if (sym[k].empty())
      st.push_back(model::kStreamRaw);
    else
      model::EncodeContextStream(sym[k], alphabets[k], c, &st);
    for (int i = 0; i < 4; ++i) out.push_back(static_cast<uint8_t>(st.size() >> (8 * i)));
    out.insert(out.end(), st.begin(), st.end());
  }
  return out;
}

Bytes MakeTwoSphereContextFile() {
  const Bytes& file = TwoSphereFile(16, model::kTwoSphereFormatContext);
  codec::ModelReader r = Must(codec::ModelReader::FromBytes(file, "seed.lfm"), "seed reader");
  // The trained codebook may hold fewer than the 16 entries asked for.
  const uint32_t book = Must(codec::VqCodebook::FromProto(r.header().codebooks(0)), "seed codebook").size();
  codec::ModelWriter w(codec::ModelKind::kTwoSphere);
  for (const auto& c : r.chunks()) {
    std::vector<uint8_t> raw = Must(r.ReadChunk(c.index), "seed chunk");
    if (c.level > 0) raw = ForceContextStreams(raw, book);
    Must(w.AddChunk(c.level, c.key, raw, 3), "2SP add chunk");
  }
  return Finish(w, r.header());
}

}  // namespace

const Bytes& TwoSphereContextFile() {
  static const Bytes b = MakeTwoSphereContextFile();
  return b;
}

const model::TwoSphereModel& TinyTwoSphereModel() {
  static const model::TwoSphereModel m = MakeTwoSphere();
  return m;
}

const Bytes& TwoSphereFile(uint32_t codebook, uint32_t coding) {
  static std::map<std::pair<uint32_t, uint32_t>, Bytes> cache;
  auto it = cache.find({codebook, coding});
  if (it == cache.end()) it = cache.emplace(std::pair{codebook, coding}, MakeTwoSphereFile(codebook, coding)).first;
  return it->second;
}

const Bytes& SppFile(int variant) {
  static std::map<int, Bytes> cache;
  auto it = cache.find(variant);
  if (it == cache.end()) it = cache.emplace(variant, MakeSppFile(variant)).first;
  return it->second;
}

Bytes HeaderOf(const Bytes& file) {
  codec::ModelReader r = Must(codec::ModelReader::FromBytes(file, "seed.lfm"), "seed reader");
  auto h = r.header_message();
  return {h.begin(), h.end()};
}

std::vector<const Bytes*> AllModelFiles() {
  std::vector<const Bytes*> v = {&TwoSphereFile(0), &TwoSphereFile(16), &TwoSphereFile(16, model::kTwoSphereFormatPlain),
                                 &TwoSphereFile(16, model::kTwoSphereFormatStreams), &TwoSphereContextFile()};
  for (int i = 0; i < kSppVariants; ++i) v.push_back(&SppFile(i));
  return v;
}

std::vector<proto::ServerMessage> StreamMessages(const Bytes& file) {
  codec::ModelReader r = Must(codec::ModelReader::FromBytes(file, "seed.lfm"), "seed reader");
  std::vector<proto::ServerMessage> out;
  proto::ServerMessage start;
  proto::StreamStart* s = start.mutable_stream_start();
  s->set_stream_id(1);
  s->set_model(r.header().name());
  s->set_kind(static_cast<proto::ModelKind>(static_cast<uint32_t>(r.kind())));
  s->set_fingerprint(Crc32c(file.data(), file.size()));
  auto hm = r.header_message();
  s->set_header(std::string(hm.begin(), hm.end()));
  s->set_chunk_count(static_cast<uint32_t>(r.chunks().size()));
  std::vector<uint32_t> per_level;
  for (const auto& c : r.chunks()) {
    if (per_level.size() <= c.level) per_level.resize(c.level + 1, 0);
    ++per_level[c.level];
  }
  for (uint32_t n : per_level) s->add_chunks_per_level(n);
  s->set_max_level(static_cast<uint32_t>(per_level.size() - 1));
  s->set_chunks_to_send(static_cast<uint32_t>(r.chunks().size()));
  out.push_back(start);
  for (const auto& c : r.chunks()) {
    proto::ServerMessage m;
    proto::Chunk* k = m.mutable_chunk();
    k->set_stream_id(1);
    k->set_index(c.index);
    k->set_level(c.level);
    k->set_key(c.key);
    k->set_offset(c.offset);
    k->set_raw_size(c.raw_size);
    k->set_crc32c(c.crc32c);
    k->set_compression(static_cast<uint32_t>(c.compression));
    auto st = r.stored_chunk(c.index);
    k->set_data(std::string(st.begin(), st.end()));
    out.push_back(m);
  }
  proto::ServerMessage lc;
  lc.mutable_level_complete()->set_stream_id(1);
  lc.mutable_level_complete()->set_level(0);
  lc.mutable_level_complete()->set_chunks_in_level(per_level[0]);
  out.push_back(lc);
  proto::ServerMessage done;
  done.mutable_stream_complete()->set_stream_id(1);
  done.mutable_stream_complete()->set_chunks_sent(static_cast<uint32_t>(r.chunks().size()));
  out.push_back(done);
  return out;
}

std::vector<proto::ServerMessage> StreamMessagesV2(const Bytes& file) {
  std::vector<proto::ServerMessage> v1 = StreamMessages(file);
  codec::ModelReader r = Must(codec::ModelReader::FromBytes(file, "seed.lfm"), "seed reader");
  model::ModelHeader head = r.header(), rest;
  *rest.mutable_codebooks() = head.codebooks();
  head.clear_codebooks();
  std::vector<proto::ServerMessage> out;
  for (proto::ServerMessage& m : v1) {
    if (m.has_stream_start() && rest.codebooks_size() > 0) {
      m.mutable_stream_start()->set_header(head.SerializeAsString());
      m.mutable_stream_start()->set_header_rest_bytes(static_cast<uint32_t>(rest.ByteSizeLong()));
    }
    if (m.has_chunk() && m.chunk().level() >= 1 && rest.codebooks_size() > 0) {
      proto::ServerMessage hr;
      hr.mutable_header_rest()->set_stream_id(1);
      hr.mutable_header_rest()->set_data(rest.SerializeAsString());
      out.push_back(hr);
      rest.clear_codebooks();
    }
    out.push_back(m);
  }
  return out;
}

std::vector<proto::ClientMessage> SampleClientMessages() {
  std::vector<proto::ClientMessage> v(6);
  v[0].mutable_hello()->set_protocol_version(proto::kProtocolVersion);
  v[0].mutable_hello()->set_client_name("fuzz");
  v[0].mutable_hello()->set_access_token("token");
  v[1].mutable_catalog_request();
  proto::Subscribe* s = v[2].mutable_subscribe();
  s->set_stream_id(3);
  s->set_model("wuson");
  s->set_max_level(4);
  s->set_held_chunks(std::string("\x05\x00\xff", 3));
  s->set_fingerprint(0x1234567890abcdefull);
  proto::ViewUpdate* u = v[3].mutable_view_update();
  u->set_stream_id(3);
  u->mutable_view()->mutable_eye()->set_z(3);
  u->mutable_view()->mutable_direction()->set_z(-1);
  u->mutable_view()->set_fov_y_deg(40);
  u->mutable_view()->set_aspect(1.5);
  v[4].mutable_cancel()->set_stream_id(3);
  v[5].mutable_ping()->set_nonce(99);
  return v;
}

}  // namespace lf::fuzz
