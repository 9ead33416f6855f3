// Shared pieces of the fuzz targets (tests/fuzz/README section in the project
// README): the entry point every target defines, the seed corpus every target
// makes with the real encoders, a reader that splits a fuzz input into fields,
// and LF_FUZZ_CHECK, which aborts (a crash the fuzzer reports) when an
// invariant of a successful decode fails.
//
// A target file defines
//   extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);
//   std::vector<std::vector<uint8_t>> lf::fuzz::Seeds();
// and is linked either with libFuzzer (LF_FUZZ=ON, clang) or with
// fuzz_driver_main.cc (every build: seeds + deterministic mutations, a ctest).
#pragma once

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <initializer_list>
#include <span>
#include <string>
#include <vector>

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size);

namespace lf::fuzz {

using Bytes = std::vector<uint8_t>;

// The seed corpus of this target: valid inputs made by the real encoders.
std::vector<Bytes> Seeds();

[[noreturn]] inline void Fail(const char* file, int line, const char* what) {
  std::fprintf(stderr, "%s:%d: fuzz invariant failed: %s\n", file, line, what);
  std::abort();
}
#define LF_FUZZ_CHECK(cond) \
  do {                      \
    if (!(cond)) ::lf::fuzz::Fail(__FILE__, __LINE__, #cond); \
  } while (0)

// Reads fields off the front of a fuzz input; past the end, numbers read as 0
// and byte runs come out short (never an error: every input is some test).
class Input {
 public:
  Input(const uint8_t* data, size_t size) : p_(data), end_(data + size) {}
  size_t remaining() const { return static_cast<size_t>(end_ - p_); }
  bool empty() const { return p_ == end_; }
  uint8_t U8() { return p_ < end_ ? *p_++ : 0; }
  uint16_t U16() { return static_cast<uint16_t>(U8() | (U8() << 8)); }
  uint32_t U32() { return U16() | (static_cast<uint32_t>(U16()) << 16); }
  uint64_t U64() { return U32() | (static_cast<uint64_t>(U32()) << 32); }
  std::span<const uint8_t> Take(size_t n) {
    n = std::min(n, remaining());
    std::span<const uint8_t> s(p_, n);
    p_ += n;
    return s;
  }
  // A run prefixed by its u32 length (clamped to what is left).
  std::span<const uint8_t> Blob() { return Take(U32()); }
  std::span<const uint8_t> Rest() { return Take(remaining()); }

 private:
  const uint8_t* p_;
  const uint8_t* end_;
};

// The writers matching Input, for building seeds.
inline void PutU8(Bytes* b, uint8_t v) { b->push_back(v); }
inline void PutU16(Bytes* b, uint16_t v) {
  PutU8(b, static_cast<uint8_t>(v));
  PutU8(b, static_cast<uint8_t>(v >> 8));
}
inline void PutU32(Bytes* b, uint32_t v) {
  PutU16(b, static_cast<uint16_t>(v));
  PutU16(b, static_cast<uint16_t>(v >> 16));
}
inline void PutU64(Bytes* b, uint64_t v) {
  PutU32(b, static_cast<uint32_t>(v));
  PutU32(b, static_cast<uint32_t>(v >> 32));
}
inline void PutBytes(Bytes* b, std::span<const uint8_t> s) { b->insert(b->end(), s.begin(), s.end()); }
inline void PutBytes(Bytes* b, const std::string& s) { b->insert(b->end(), s.begin(), s.end()); }
inline void PutBlob(Bytes* b, std::span<const uint8_t> s) {
  PutU32(b, static_cast<uint32_t>(s.size()));
  PutBytes(b, s);
}
inline void PutBlob(Bytes* b, const std::string& s) {
  PutU32(b, static_cast<uint32_t>(s.size()));
  PutBytes(b, s);
}
// A seed of the image coders' targets: a few leading bytes (which coder, the
// size, a channel count or mask flag: as the target reads them with U8) and
// then the coded blob.
inline Bytes HeadedSeed(std::initializer_list<uint8_t> head, std::span<const uint8_t> blob) {
  Bytes b(head);
  PutBytes(&b, blob);
  return b;
}
// The input of the image coders' targets, as ImageSeed writes it: [u8
// decoder][u8 width][u8 height][u8 extra: a channel count or a mask kind][blob].
struct ImageInput {
  uint8_t decoder;  // the first byte modulo the target's decoder count
  uint32_t w, h;
  uint8_t extra;
  std::span<const uint8_t> blob;
  size_t texels;  // w * h
};
inline ImageInput ReadImageInput(const uint8_t* data, size_t size, uint8_t decoders) {
  Input in(data, size);
  ImageInput r;
  r.decoder = in.U8() % decoders;
  r.w = in.U8();
  r.h = in.U8();
  r.extra = in.U8();
  r.blob = in.Rest();
  r.texels = size_t{r.w} * r.h;
  return r;
}
inline Bytes ImageSeed(uint8_t decoder, uint32_t w, uint32_t h, uint8_t extra, std::span<const uint8_t> blob) {
  return HeadedSeed({decoder, static_cast<uint8_t>(w), static_cast<uint8_t>(h), extra}, blob);
}
inline Bytes ToBytes(const std::string& s) { return Bytes(s.begin(), s.end()); }
inline std::span<const uint8_t> AsSpan(const std::string& s) {
  return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
}

}  // namespace lf::fuzz
