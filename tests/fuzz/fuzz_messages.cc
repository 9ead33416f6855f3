// Fuzz target: protocol/validate.h ParseClientMessage / ParseServerMessage (one
// frame's payload). Input: [u8 direction and limits][payload].
// Invariants of an accepted message: it validates again; its serialization
// parses and validates; serializing that gives the same bytes.
#include <string>

#include "protocol/framing.h"
#include "protocol/validate.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

template <typename M, typename L, typename Parse, typename Validate>
void Check(std::span<const uint8_t> frame, const L& limits, Parse parse, Validate validate) {
  lf::StatusOr<M> m = parse(frame, limits);
  if (!m.ok()) {
    LF_FUZZ_CHECK(!m.status().message().empty());
    return;
  }
  LF_FUZZ_CHECK(validate(*m, limits).ok());
  LF_FUZZ_CHECK(lf::proto::MessageName(*m) != nullptr);
  std::string s = m->SerializeAsString();
  lf::StatusOr<M> again = parse(lf::fuzz::AsSpan(s), limits);
  LF_FUZZ_CHECK(again.ok());
  LF_FUZZ_CHECK(again->SerializeAsString() == s);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  lf::fuzz::Input in(data, size);
  uint8_t mode = in.U8();
  std::span<const uint8_t> frame = in.Rest();
  if (mode & 1) {
    lf::proto::ServerLimits limits;
    if (mode & 2) {  // small limits, so that the limit checks are reached
      limits.max_chunk_bytes = 64;
      limits.max_header_bytes = 64;
      limits.max_levels = 2;
      limits.max_chunk_count = 8;
      limits.max_catalog_entries = 2;
      limits.max_text_bytes = 8;
    }
    Check<lf::proto::ServerMessage>(frame, limits, lf::proto::ParseServerMessage, lf::proto::ValidateServerMessage);
  } else {
    lf::proto::ClientLimits limits;
    if (mode & 2) {
      limits.max_name_bytes = 4;
      limits.max_token_bytes = 4;
      limits.max_held_bitmap_bytes = 2;
      limits.max_eye_distance = 10;
    }
    Check<lf::proto::ClientMessage>(frame, limits, lf::proto::ParseClientMessage, lf::proto::ValidateClientMessage);
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  for (const auto& m : SampleClientMessages())
    for (uint8_t mode : {0, 2}) {
      Bytes b;
      PutU8(&b, mode);
      PutBytes(&b, m.SerializeAsString());
      seeds.push_back(b);
    }
  auto server = StreamMessages(TwoSphereFile(16));
  for (proto::ServerMessage& m : StreamMessagesV2(TwoSphereFile(16)))  // protocol 2: StreamStart + HeaderRest
    if (m.has_stream_start() || m.has_header_rest()) server.insert(server.begin() + 1, m);
  proto::ServerMessage w;
  w.mutable_welcome()->set_protocol_version(1);
  w.mutable_welcome()->set_server_name("lfserve");
  w.mutable_welcome()->set_max_client_frame_bytes(65536);
  server.push_back(w);
  proto::ServerMessage cat;
  auto* e = cat.mutable_catalog()->add_models();
  e->set_name("wuson");
  e->set_kind(proto::MODEL_KIND_SPHERE_PLANE);
  e->set_chunk_count(4);
  e->add_chunks_per_level(1);
  e->add_chunks_per_level(3);
  server.push_back(cat);
  proto::ServerMessage err;
  err.mutable_error()->set_message("no such model");
  err.mutable_error()->set_fatal(true);
  server.push_back(err);
  proto::ServerMessage pong;
  pong.mutable_pong()->set_nonce(7);
  server.push_back(pong);
  for (size_t i = 0; i < server.size(); ++i) {
    if (i > 3 && i + 6 < server.size()) continue;  // a few chunks are enough
    for (uint8_t mode : {1, 3}) {
      Bytes b;
      PutU8(&b, mode);
      PutBytes(&b, server[i].SerializeAsString());
      seeds.push_back(b);
    }
  }
  return seeds;
}
