// Fuzz target: client/lfload/chunk_peek.h PeekChunk, lfload's zero-copy
// reader of chunk frames. Input: [u8 limits][frame payload].
// Invariants: the data span lies inside the frame; raw_size and data within
// the limit; when the ordinary parser (ParseServerMessage) also accepts the
// frame as a chunk, both readers agree on every field.
#include <cstring>

#include "client/lfload/chunk_peek.h"
#include "protocol/validate.h"
#include "tests/fuzz/fuzz_seeds.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  lf::fuzz::Input in(data, size);
  lf::proto::ServerLimits limits;
  if (in.U8() & 1) limits.max_chunk_bytes = 64;
  std::span<const uint8_t> frame = in.Rest();
  if (!lf::load::IsChunkFrame(frame)) return 0;
  auto v = lf::load::PeekChunk(frame, limits);
  if (!v.ok()) return 0;
  LF_FUZZ_CHECK(v->data.size() <= limits.max_chunk_bytes && v->raw_size <= limits.max_chunk_bytes);
  LF_FUZZ_CHECK(v->data.empty() ||
                (v->data.data() >= frame.data() && v->data.data() + v->data.size() <= frame.data() + frame.size()));
  auto m = lf::proto::ParseServerMessage(frame, limits);
  if (m.ok() && m->has_chunk()) {
    const auto& c = m->chunk();
    LF_FUZZ_CHECK(c.stream_id() == v->stream_id && c.index() == v->index && c.level() == v->level);
    LF_FUZZ_CHECK(c.key() == v->key && c.offset() == v->offset && c.raw_size() == v->raw_size);
    LF_FUZZ_CHECK(c.crc32c() == v->crc32c && c.compression() == v->compression);
    LF_FUZZ_CHECK(c.data().size() == v->data.size() &&
                  (v->data.empty() || std::memcmp(c.data().data(), v->data.data(), v->data.size()) == 0));
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  auto msgs = StreamMessages(SppFile(1));
  for (size_t i = 1; i < msgs.size() && i < 4; ++i)
    for (uint8_t mode : {0, 1}) {
      Bytes b;
      PutU8(&b, mode);
      PutBytes(&b, msgs[i].SerializeAsString());
      seeds.push_back(b);
    }
  proto::ServerMessage empty;  // a chunk with every field zero
  empty.mutable_chunk();
  Bytes b;
  PutU8(&b, 0);
  PutBytes(&b, empty.SerializeAsString());
  seeds.push_back(b);
  return seeds;
}
