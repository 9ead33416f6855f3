// The rANS streams of the 2SP chunk coding 2 (common/model/two_sphere_rans.h):
// round trips over alphabets and distributions, the raw fallback, and bad
// streams (truncated, oversized, corrupted tables and states).
#include "common/model/two_sphere_rans.h"

#include <random>

#include <gtest/gtest.h>

namespace lf::model {
namespace {

std::vector<uint16_t> Skewed(size_t n, uint32_t alphabet, double p, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::geometric_distribution<uint32_t> g(p);
  std::vector<uint16_t> v(n);
  for (auto& s : v) s = static_cast<uint16_t>(g(rng) % alphabet);
  return v;
}

std::vector<uint16_t> RoundTrip(const std::vector<uint16_t>& sym, uint32_t alphabet, std::vector<uint8_t>* bytes) {
  bytes->clear();
  EncodeStream(sym, alphabet, bytes);
  std::vector<uint16_t> out(sym.size());
  Status s = DecodeStream(*bytes, alphabet, out, "t");
  EXPECT_TRUE(s.ok()) << s.ToString();
  return out;
}

TEST(TwoSphereRans, RoundTripsOverAlphabetsAndDistributions) {
  std::vector<uint8_t> bytes;
  for (uint32_t alphabet : {1u, 2u, 256u, 4096u, 65536u})
    for (double p : {0.9, 0.05, 0.001})
      for (size_t n : {size_t{1}, size_t{7}, size_t{5000}, size_t{200000}}) {
        auto sym = Skewed(n, alphabet, p, alphabet + n);
        EXPECT_EQ(RoundTrip(sym, alphabet, &bytes), sym) << alphabet << " " << p << " " << n;
      }
  // A skewed stream codes well below its raw size (2 bits of entropy vs 8).
  auto sym = Skewed(100000, 256, 0.5, 3);
  RoundTrip(sym, 256, &bytes);
  EXPECT_NE(bytes[0], kStreamRaw);
  EXPECT_LT(bytes.size(), 100000u / 3);
  // A codeword-like stream (4096 symbols, no repeats to find): rANS.
  auto cw = Skewed(100000, 4096, 0.002, 5);
  RoundTrip(cw, 4096, &bytes);
  EXPECT_EQ(bytes[0], kStreamRans);
  // Every symbol of a 65536 alphabet used once: frequencies of 1, still exact.
  std::vector<uint16_t> all(65536);
  for (uint32_t i = 0; i < 65536; ++i) all[i] = static_cast<uint16_t>((i * 40503u) & 0xFFFF);
  EXPECT_EQ(RoundTrip(all, 65536, &bytes), all);
  // Nothing to code: the method byte alone.
  RoundTrip({}, 256, &bytes);
  EXPECT_EQ(bytes, std::vector<uint8_t>{kStreamRaw});
}

TEST(TwoSphereRans, UniformShortStreamsAreStoredRaw) {
  std::vector<uint16_t> sym = {1, 200, 3000, 4095};
  std::vector<uint8_t> bytes;
  EXPECT_EQ(RoundTrip(sym, 4096, &bytes), sym);
  EXPECT_EQ(bytes.size(), 1u + 8u);
  EXPECT_EQ(bytes[0], kStreamRaw);
}

TEST(TwoSphereRans, RepeatsAreCodedWithZstd) {
  std::vector<uint16_t> sym;
  for (int r = 0; r < 2000; ++r)
    for (uint16_t v : {3, 250, 17, 99, 4000, 12, 7, 1234}) sym.push_back(v);
  std::vector<uint8_t> bytes;
  EXPECT_EQ(RoundTrip(sym, 4096, &bytes), sym);
  EXPECT_EQ(bytes[0], kStreamZstd);
  EXPECT_LT(bytes.size(), 200u);
  std::vector<uint16_t> out(sym.size());
  std::vector<uint8_t> bad = bytes;
  bad.resize(bad.size() - 3);
  EXPECT_EQ(DecodeStream(bad, 4096, out, "t").code(), Status::Code::kCorruption);
  out.resize(sym.size() + 1);  // the frame's content size differs from the count's
  Status s = DecodeStream(bytes, 4096, out, "t");
  EXPECT_NE(s.message().find("zstd stream holds"), std::string::npos) << s.ToString();
  // Decoded symbols are checked against the alphabet.
  out.resize(sym.size());
  EXPECT_EQ(DecodeStream(bytes, 1000, out, "t").code(), Status::Code::kCorruption);
  EXPECT_EQ(DecodeStream(std::vector<uint8_t>{kStreamZstd, 1, 2, 3}, 4096, out, "t").code(),
            Status::Code::kCorruption);
}

void ExpectBad(const std::vector<uint8_t>& bytes, uint32_t alphabet, size_t n, const std::string& needle) {
  std::vector<uint16_t> out(n);
  Status s = DecodeStream(bytes, alphabet, out, "codewords");
  EXPECT_EQ(s.code(), Status::Code::kCorruption) << s.ToString();
  EXPECT_NE(s.message().find("codewords: "), std::string::npos) << s.ToString();
  EXPECT_NE(s.message().find(needle), std::string::npos) << s.ToString();
}

TEST(TwoSphereRans, BadStreamsAreCorruption) {
  auto sym = Skewed(20000, 4096, 0.01, 9);
  std::vector<uint8_t> good;
  EncodeStream(sym, 4096, &good);
  ASSERT_EQ(good[0], kStreamRans);
  ExpectBad({}, 4096, 5, "empty stream");
  ExpectBad({7}, 4096, 5, "unknown stream method 7");
  ExpectBad({kStreamRaw, 1, 2, 3}, 4096, 2, "raw stream has 3 bytes, expected 4");
  ExpectBad({kStreamRaw, 1, 2, 200}, 100, 3, "symbol 200 is outside the alphabet of 100");
  ExpectBad({kStreamRaw, 0x00, 0x20}, 4096, 1, "symbol 8192 is outside");
  ExpectBad({kStreamRans, 0x80, 0x80, 0x80, 0x01}, 4096, 1, "frequency table");
  ExpectBad({kStreamRans, 0x00, 0xFF, 0x7F}, 256, 1, "zero run past the alphabet");
  ExpectBad({kStreamRans, 0x01, 0x00, 0x00}, 2, 1, "sum to 1");
  std::vector<uint8_t> extra = good;
  extra.push_back(0);
  ExpectBad(extra, 4096, sym.size(), "after the rANS data");
  // Fewer symbols asked for than coded: bytes left over (or the state differs).
  {
    std::vector<uint16_t> out(sym.size() - 1);
    EXPECT_EQ(DecodeStream(good, 4096, out, "codewords").code(), Status::Code::kCorruption);
  }
  // Every truncation is refused.
  for (size_t cut = 0; cut < good.size(); cut += 1 + good.size() / 200) {
    std::vector<uint8_t> t(good.begin(), good.begin() + cut);
    std::vector<uint16_t> out(sym.size());
    EXPECT_EQ(DecodeStream(t, 4096, out, "codewords").code(), Status::Code::kCorruption) << cut;
  }
  // A table for a smaller alphabet than the decoder's: the table does not end where it should.
  std::vector<uint16_t> out(sym.size());
  EXPECT_FALSE(DecodeStream(good, 65536, out, "codewords").ok());
  // Flipped bytes never crash; most are caught by the final state check.
  int caught = 0, tries = 0;
  for (size_t at = 1; at < good.size(); at += 1 + good.size() / 300, ++tries) {
    std::vector<uint8_t> b = good;
    b[at] ^= 0x21;
    Status s = DecodeStream(b, 4096, out, "codewords");
    if (!s.ok()) {
      EXPECT_EQ(s.code(), Status::Code::kCorruption);
      ++caught;
    }
  }
  EXPECT_GT(caught, tries * 9 / 10);
}

}  // namespace
}  // namespace lf::model
