// The streams of the 2SP chunk codings 2 and 3 (common/model/two_sphere_rans.h):
// round trips over alphabets and distributions, the raw fallback, the
// context-coded method of coding 3 on every stream role, and bad streams
// (truncated, oversized, corrupted tables, states and context-coded data).
#include "common/model/two_sphere_rans.h"

#include <algorithm>
#include <cmath>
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

// ---- Method 3 (context-coded, chunk coding 3) -----------------------------------

// Deltas like a 2SP chunk's: Laplacian-ish bytes whose scale changes slowly
// along the stream (neighbouring children are alike), stored mod 256.
std::vector<uint16_t> LocalDeltas(size_t n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::vector<uint16_t> v(n);
  double scale = 2;
  for (size_t i = 0; i < n; ++i) {
    if (i % 16 == 0) scale = std::exp(std::uniform_real_distribution<double>(-1, 4)(rng));
    std::exponential_distribution<double> e(1.0 / scale);
    int d = static_cast<int>(e(rng)) * (rng() & 1 ? 1 : -1);
    v[i] = static_cast<uint8_t>(std::clamp(d, -128, 127));
  }
  return v;
}

std::vector<uint16_t> RoundTripContext(const std::vector<uint16_t>& sym, uint32_t alphabet, const StreamContext& c,
                                       std::vector<uint8_t>* bytes) {
  bytes->clear();
  EncodeStream(sym, alphabet, bytes, &c);
  std::vector<uint16_t> out(sym.size());
  Status s = DecodeStream(*bytes, alphabet, out, "t", &c);
  EXPECT_TRUE(s.ok()) << s.ToString();
  return out;
}

TEST(TwoSphereContextStreams, EveryRoleRoundTripsAndBeatsOrder0OnLocalData) {
  const size_t n = 60000;
  auto dg = LocalDeltas(n, 1);
  auto drg = LocalDeltas(n, 2), dbg = LocalDeltas(n, 3);
  // Chroma that follows the luma's scale (as on a real scan).
  for (size_t i = 0; i < n; ++i) {
    const int g = static_cast<int8_t>(static_cast<uint8_t>(dg[i]));
    drg[i] = static_cast<uint8_t>(g / 3 + static_cast<int8_t>(static_cast<uint8_t>(drg[i])) / 8);
    dbg[i] = static_cast<uint8_t>(-g / 4 + static_cast<int8_t>(static_cast<uint8_t>(drg[i])) / 2);
  }
  std::vector<uint16_t> kinds(n), low(n / 16), high(n / 16), cw(n / 4);
  std::mt19937_64 rng(4);
  // Kinds in random runs (a Markov chain); masks mostly 0, in runs, the high
  // byte mostly like the low one.
  for (size_t i = 0; i < n; ++i) kinds[i] = i == 0 ? 1 : (rng() % 20 == 0 ? 1 - kinds[i - 1] : kinds[i - 1]);
  bool busy = false;
  for (size_t i = 0; i < low.size(); ++i) {
    if (rng() % 10 == 0) busy = !busy;
    low[i] = busy ? static_cast<uint16_t>(rng() % 256) : 0;
    high[i] = low[i] && rng() % 3 ? static_cast<uint16_t>(rng() % 4 ? low[i] : rng() % 256) : 0;
  }
  for (size_t i = 0; i < cw.size(); ++i)  // codewords in slowly drifting ranges of 4096
    cw[i] = static_cast<uint16_t>(((i / 300) % 16) * 256 + rng() % 256);
  struct Case {
    std::vector<uint16_t>* sym;
    uint32_t alphabet;
    StreamContext c;
  };
  const Case cases[] = {
      {&kinds, 2, {StreamRole::kKinds, {}, {}}},
      {&cw, 4096, {StreamRole::kCodewords, {}, {}}},
      {&low, 256, {StreamRole::kMaskLow, {}, {}}},
      {&high, 256, {StreamRole::kMaskHigh, low, {}}},
      {&dg, 256, {StreamRole::kGDeltas, {}, {}}},
      {&drg, 256, {StreamRole::kRGDeltas, dg, {}}},
      {&dbg, 256, {StreamRole::kBGDeltas, dg, drg}},
  };
  std::vector<uint8_t> cx, plain;
  for (const Case& k : cases) {
    SCOPED_TRACE(static_cast<int>(k.c.role));
    EXPECT_EQ(RoundTripContext(*k.sym, k.alphabet, k.c, &cx), *k.sym);
    if (k.c.role == StreamRole::kMaskHigh) continue;  // long zero runs: zstd may win, any method round-trips
    EXPECT_EQ(cx[0], kStreamContext);
    EncodeStream(*k.sym, k.alphabet, &(plain = {}));  // coding 2's best
    EXPECT_LT(cx.size(), plain.size());
  }
  // The deltas: at least 2% under order-0 rANS (3.3% measured on this data).
  EncodeStream(dg, 256, &(plain = {}));
  RoundTripContext(dg, 256, cases[4].c, &cx);
  EXPECT_LT(cx.size(), plain.size() * 98 / 100) << cx.size() << " vs " << plain.size();
  // Short and degenerate streams still round-trip (whatever method wins).
  for (size_t len : {size_t{1}, size_t{2}, size_t{5}, size_t{17}}) {
    std::vector<uint16_t> a(dg.begin(), dg.begin() + len), side(dg.begin() + 1, dg.begin() + 1 + len);
    const StreamContext c{StreamRole::kBGDeltas, side, side};
    EXPECT_EQ(RoundTripContext(a, 256, c, &cx), a);
  }
  std::vector<uint16_t> zeros(5000, 0), ones(5000, 1);
  EXPECT_EQ(RoundTripContext(zeros, 256, cases[4].c, &cx), zeros);
  EXPECT_EQ(RoundTripContext(ones, 1u << 16, cases[1].c, &cx), ones);
}

// The method-3 bytes alone (whatever EncodeStream would pick), for the bad-input tests.
std::vector<uint8_t> ContextBytes(const std::vector<uint16_t>& sym, const StreamContext& c) {
  std::vector<uint8_t> b;
  EncodeStream(sym, 256, &b, &c);
  EXPECT_EQ(b[0], kStreamContext);
  return b;
}

TEST(TwoSphereContextStreams, BadStreamsAreCorruption) {
  auto dg = LocalDeltas(20000, 7);
  const StreamContext c{StreamRole::kGDeltas, {}, {}};
  const std::vector<uint8_t> good = ContextBytes(dg, c);
  std::vector<uint16_t> out(dg.size());
  // Coding 2 has no method 3: refused without a context model.
  Status s = DecodeStream(good, 256, out, "G deltas");
  EXPECT_NE(s.message().find("unknown stream method 3"), std::string::npos) << s.ToString();
  auto expect_bad = [&](const std::vector<uint8_t>& b, const StreamContext& ctx, size_t count, const std::string& needle) {
    std::vector<uint16_t> o(count);
    Status st = DecodeStream(b, 256, o, "G deltas", &ctx);
    EXPECT_EQ(st.code(), Status::Code::kCorruption) << st.ToString();
    EXPECT_NE(st.message().find("G deltas: "), std::string::npos) << st.ToString();
    EXPECT_NE(st.message().find(needle), std::string::npos) << st.ToString();
  };
  expect_bad({kStreamContext, 0, 1, 2}, c, 10, "stream start");
  expect_bad({kStreamContext, 7, 0, 0, 0, 0, 0}, c, 10, "stream start");  // the leading byte is always 0
  expect_bad({kStreamContext, 0, 0xFF, 0xFF, 0xFF, 0xFF}, c, 10, "stream start");  // code not below the range
  expect_bad(good, c, 0, "of no symbols");
  std::vector<uint8_t> extra = good;
  extra.push_back(0x55);
  expect_bad(extra, c, dg.size(), "does not end with its data");
  expect_bad(good, c, dg.size() + 1000, "truncated context-coded data");
  // A role whose side streams are missing.
  expect_bad(good, StreamContext{StreamRole::kRGDeltas, {}, {}}, dg.size(), "without its side streams");
  // Every truncation is refused.
  for (size_t cut = 0; cut < good.size(); cut += 1 + good.size() / 200) {
    std::vector<uint8_t> t(good.begin(), good.begin() + cut);
    EXPECT_EQ(DecodeStream(t, 256, out, "G deltas", &c).code(), Status::Code::kCorruption) << cut;
  }
  // Flipped bytes never crash; most are caught (the decoder's byte count or
  // code range then disagrees with the data's end).
  int caught = 0, tries = 0;
  for (size_t at = 1; at + 8 < good.size(); at += 1 + good.size() / 300, ++tries) {
    std::vector<uint8_t> b = good;
    b[at] ^= 0x21;
    Status st = DecodeStream(b, 256, out, "G deltas", &c);
    if (!st.ok()) {
      EXPECT_EQ(st.code(), Status::Code::kCorruption);
      ++caught;
    }
  }
  EXPECT_GT(caught, tries / 2) << caught << " of " << tries;
  // Symbols outside a non-power-of-two alphabet are refused.
  std::vector<uint16_t> big(3000);
  std::mt19937_64 rng(5);
  for (size_t i = 0; i < big.size(); ++i) big[i] = static_cast<uint16_t>(rng() % 7 == 0 ? 999 : (i / 100) * 16 + rng() % 13);
  std::vector<uint8_t> b;
  const StreamContext cwc{StreamRole::kCodewords, {}, {}};
  EncodeStream(big, 1000, &b, &cwc);
  ASSERT_EQ(b[0], kStreamContext);
  std::vector<uint16_t> o(big.size());
  Status st = DecodeStream(b, 600, o, "codewords", &cwc);
  EXPECT_EQ(st.code(), Status::Code::kCorruption);
}

}  // namespace
}  // namespace lf::model
