// Fuzz target: protocol/framing.h FrameDecoder (the server's and the client's
// incremental frame parser). Input: [u8 feed size][u16 frame limit][stream].
// The stream is fed in pieces (Prepare/Commit and Append alternately).
// Invariants: every frame is within the limit; the frames re-framed
// canonically decode to the same frames in one go; the bytes consumed never
// exceed the bytes fed; an error is sticky and has a message.
#include <string>
#include <vector>

#include "protocol/framing.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

using lf::proto::FrameDecoder;

std::vector<std::string> DecodeAll(FrameDecoder& d, std::span<const uint8_t> stream, size_t piece, bool* error) {
  std::vector<std::string> frames;
  size_t at = 0;
  bool use_prepare = false;
  *error = false;
  for (;;) {
    std::span<const uint8_t> f;
    FrameDecoder::Result r = d.Next(&f);
    if (r == FrameDecoder::Result::kFrame) {
      LF_FUZZ_CHECK(f.size() <= d.max_frame_bytes());
      frames.emplace_back(reinterpret_cast<const char*>(f.data()), f.size());
      continue;
    }
    if (r == FrameDecoder::Result::kError) {
      LF_FUZZ_CHECK(!d.status().ok());
      std::span<const uint8_t> g;
      LF_FUZZ_CHECK(d.Next(&g) == FrameDecoder::Result::kError);  // sticky
      *error = true;
      return frames;
    }
    if (at == stream.size()) break;
    size_t n = std::min(piece, stream.size() - at);
    if (use_prepare) {
      std::span<uint8_t> room = d.Prepare(n);
      LF_FUZZ_CHECK(room.size() >= 1);
      n = std::min(n, room.size());
      std::memcpy(room.data(), stream.data() + at, n);
      d.Commit(n);
    } else {
      d.Append(stream.subspan(at, n));
    }
    use_prepare = !use_prepare;
    at += n;
    LF_FUZZ_CHECK(d.buffered_bytes() <= at);
  }
  (void)d.Finish();
  return frames;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  lf::fuzz::Input in(data, size);
  size_t piece = 1 + in.U8();
  if (piece == 256) piece = SIZE_MAX;
  size_t limit = in.U16();
  std::span<const uint8_t> stream = in.Rest();
  FrameDecoder d(limit, 16);
  bool error = false;
  std::vector<std::string> frames = DecodeAll(d, stream, piece, &error);
  size_t consumed = 0;
  std::string rebuilt;
  for (const std::string& f : frames) {
    consumed += lf::proto::Varint32Size(static_cast<uint32_t>(f.size())) + f.size();
    lf::proto::AppendVarint32(static_cast<uint32_t>(f.size()), &rebuilt);
    rebuilt += f;
  }
  // A non-canonical prefix (0x80 0x00) is longer than the canonical one.
  LF_FUZZ_CHECK(consumed <= stream.size());
  FrameDecoder again(limit, 16);
  bool error2 = false;
  std::vector<std::string> frames2 = DecodeAll(again, lf::fuzz::AsSpan(rebuilt), SIZE_MAX, &error2);
  LF_FUZZ_CHECK(!error2);
  LF_FUZZ_CHECK(frames2 == frames);
  LF_FUZZ_CHECK(again.Finish().ok());
  if (!error && d.Finish().ok()) LF_FUZZ_CHECK(!d.InPartialFrame());
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  std::string stream;
  for (const auto& m : SampleClientMessages()) (void)lf::proto::AppendFrame(m, 65535, &stream);
  for (uint8_t piece : {0, 6, 255}) {
    Bytes b;
    PutU8(&b, piece);
    PutU16(&b, 65535);
    PutBytes(&b, stream);
    seeds.push_back(b);
  }
  std::string server;
  for (const auto& m : StreamMessages(SppFile(0))) (void)lf::proto::AppendFrame(m, 65535, &server);
  Bytes b;
  PutU8(&b, 100);
  PutU16(&b, 65535);
  PutBytes(&b, server);
  seeds.push_back(b);
  Bytes tiny;  // a limit of 3: the second frame is over it
  PutU8(&tiny, 0);
  PutU16(&tiny, 3);
  PutBytes(&tiny, std::string("\x02hi\x05hello", 9));
  seeds.push_back(tiny);
  return seeds;
}
