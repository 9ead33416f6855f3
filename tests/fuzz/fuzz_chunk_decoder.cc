// Fuzz target: common/codec/model_file.h DecodeChunk and ChunkDecoder (a chunk
// whose table entry and bytes came from the wire).
// Input: [u32 raw_size][u8 compression][u8 flags][u32 crc][stored bytes];
// flags bit 0: the CRC is recomputed (so decompression is reached), bit 1:
// DecodeInto, bit 2: a small cap. Invariants: both decoders agree (status code
// and bytes); success gives raw_size bytes within the cap; uncompressed
// chunks decode to their stored bytes.
#include "common/codec/model_file.h"
#include "common/util/checksum.h"
#include "tests/fuzz/fuzz_seeds.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace lf::codec;
  lf::fuzz::Input in(data, size);
  ChunkInfo info;
  info.index = 3;
  info.raw_size = in.U32();
  info.compression = static_cast<Compression>(in.U8());
  const uint8_t flags = in.U8();
  info.crc32c = in.U32();
  std::span<const uint8_t> stored = in.Rest();
  info.stored_size = static_cast<uint32_t>(stored.size());
  if (flags & 1) info.crc32c = lf::Crc32c(stored);
  const uint32_t cap = (flags & 4) ? 4096 : (1u << 20);  // the caller's cap (the fuzzer's memory and speed)
  static ChunkDecoder reused;  // a context reused across inputs, as a receiver does
  auto a = DecodeChunk(info, stored, cap);
  auto b = reused.Decode(info, stored, cap);
  LF_FUZZ_CHECK(a.ok() == b.ok());
  if (!a.ok()) {
    LF_FUZZ_CHECK(a.status().code() == b.status().code());
    LF_FUZZ_CHECK(a.status().message().find("chunk 3") != std::string::npos);
  } else {
    LF_FUZZ_CHECK(*a == *b);
    LF_FUZZ_CHECK(a->size() == info.raw_size && a->size() <= cap);
    if (info.compression == Compression::kNone)
      LF_FUZZ_CHECK(a->size() == stored.size() && std::equal(a->begin(), a->end(), stored.begin()));
  }
  if (flags & 2) {
    std::vector<uint8_t> out(std::min<uint32_t>(info.raw_size, cap) + ((flags & 8) ? 1 : 0));
    lf::Status s = reused.DecodeInto(info, stored, out, cap);
    if (s.ok()) {
      LF_FUZZ_CHECK(a.ok() && out == *a);
    } else if (a.ok()) {
      LF_FUZZ_CHECK(out.size() != info.raw_size);  // the only reason it may refuse then
    }
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  for (const Bytes* f : AllModelFiles()) {
    auto r = codec::ModelReader::FromBytes(*f, "seed.lfm");
    if (!r.ok()) continue;
    for (size_t i = 0; i < r->chunks().size() && i < 3; ++i) {
      const auto& c = r->chunks()[i];
      for (uint8_t flags : {0, 2, 5}) {
        Bytes b;
        PutU32(&b, c.raw_size);
        PutU8(&b, static_cast<uint8_t>(c.compression));
        PutU8(&b, flags);
        PutU32(&b, c.crc32c);
        PutBytes(&b, r->stored_chunk(c.index));
        seeds.push_back(b);
      }
    }
  }
  Bytes plain;  // an uncompressed chunk
  PutU32(&plain, 5);
  PutU8(&plain, 0);
  PutU8(&plain, 3);
  PutU32(&plain, 0);
  PutBytes(&plain, std::string("hello"));
  seeds.push_back(plain);
  return seeds;
}
