// Static rANS streams of the 2SP chunk coding 2 (two_sphere_rans.h). 32-bit
// state, byte-wise renormalization, state interval [2^23, 2^31).
#include "common/model/two_sphere_rans.h"

#include <algorithm>
#include <bit>
#include <numeric>

#include <zstd.h>

#include "common/codec/range_coder.h"

namespace lf::model {
namespace {

constexpr uint32_t kM = 1u << kRansScaleBits;
constexpr uint32_t kL = 1u << 23;

void PutVarint(std::vector<uint8_t>* b, uint32_t v) {
  while (v >= 0x80) {
    b->push_back(static_cast<uint8_t>(v | 0x80));
    v >>= 7;
  }
  b->push_back(static_cast<uint8_t>(v));
}

// Reads a varint of at most 3 bytes (values < 2^21) at *p < end.
bool GetVarint(const uint8_t** p, const uint8_t* end, uint32_t* v) {
  uint32_t r = 0;
  for (int shift = 0; shift < 21; shift += 7) {
    if (*p == end) return false;
    uint8_t b = *(*p)++;
    r |= uint32_t{b & 0x7Fu} << shift;
    if (!(b & 0x80)) {
      *v = r;
      return true;
    }
  }
  return false;
}

// Frequencies summing to kM, every used symbol >= 1 (deterministic).
std::vector<uint32_t> Normalize(const std::vector<uint64_t>& count, uint64_t n) {
  const size_t a = count.size();
  std::vector<uint32_t> f(a, 0);
  uint64_t sum = 0;
  size_t biggest = 0;
  for (size_t s = 0; s < a; ++s) {
    if (!count[s]) continue;
    f[s] = static_cast<uint32_t>(std::max<uint64_t>(1, count[s] * kM / n));
    sum += f[s];
    if (count[s] > count[biggest]) biggest = s;
  }
  if (sum < kM) {
    f[biggest] += static_cast<uint32_t>(kM - sum);
  } else if (sum > kM) {
    std::vector<uint32_t> order(a);
    std::iota(order.begin(), order.end(), 0u);
    std::stable_sort(order.begin(), order.end(), [&](uint32_t x, uint32_t y) { return f[x] > f[y]; });
    uint64_t excess = sum - kM;
    for (uint32_t s : order) {
      if (!excess) break;
      uint64_t take = std::min<uint64_t>(excess, f[s] > 1 ? f[s] - 1 : 0);
      f[s] -= static_cast<uint32_t>(take);
      excess -= take;
    }
  }
  return f;
}

void PutTable(const std::vector<uint32_t>& f, std::vector<uint8_t>* out) {
  for (size_t s = 0; s < f.size();) {
    PutVarint(out, f[s]);
    if (f[s]) {
      ++s;
      continue;
    }
    size_t run = 1;
    while (s + run < f.size() && f[s + run] == 0) ++run;
    PutVarint(out, static_cast<uint32_t>(run - 1));  // further zeros
    s += run;
  }
}

size_t RawBytes(size_t count, uint32_t alphabet) { return count * (alphabet <= 256 ? 1 : 2); }

std::vector<uint8_t> RawSymbols(std::span<const uint16_t> symbols, uint32_t alphabet) {
  std::vector<uint8_t> b;
  b.reserve(RawBytes(symbols.size(), alphabet));
  for (uint16_t s : symbols) {
    b.push_back(static_cast<uint8_t>(s));
    if (alphabet > 256) b.push_back(static_cast<uint8_t>(s >> 8));
  }
  return b;
}

// Symbols from raw bytes (RawBytes(out.size(), alphabet) of them), each checked.
Status ParseRaw(const uint8_t* p, uint32_t alphabet, std::span<uint16_t> out, const std::string& what) {
  for (size_t i = 0; i < out.size(); ++i) {
    uint32_t s = alphabet > 256 ? uint32_t{p[2 * i]} | (uint32_t{p[2 * i + 1]} << 8) : p[i];
    if (s >= alphabet)
      return Status::Corruption(what + ": symbol " + std::to_string(s) + " is outside the alphabet of " +
                                std::to_string(alphabet));
    out[i] = static_cast<uint16_t>(s);
  }
  return Status::Ok();
}

// ---- Method 3: context-coded binary decisions ---------------------------------
//
// The LZMA-style binary range coder of common/codec/range_coder.h (32-bit
// range, carry through a cached byte, 12-bit probabilities), with its own
// probability model. Each probability is the mean of a fast (rate 1/16)
// and a slow (rate 1/128) estimate, 16 bits each, so it follows local changes
// and still settles on stationary data. A symbol is mapped (deltas: zigzag of
// the signed byte, else itself) and coded MSB first down a binary tree of
// `bits` levels; tree node n (1 .. 2^bits - 1) and the context c select the
// probability. Everything is integer arithmetic: the bytes depend on nothing
// but the symbols.

struct BitModel {
  uint16_t fast = 1u << 15, slow = 1u << 15;  // probability of a 0, of 2^16
  uint32_t P12() const {
    const uint32_t p = (uint32_t{fast} + slow) >> 5;
    return p < 1 ? 1 : p > 4095 ? 4095 : p;
  }
  void Update(uint32_t bit) {
    if (bit) {
      fast = static_cast<uint16_t>(fast - (fast >> 4));
      slow = static_cast<uint16_t>(slow - (slow >> 7));
    } else {
      fast = static_cast<uint16_t>(fast + ((65536u - fast) >> 4));
      slow = static_cast<uint16_t>(slow + ((65536u - slow) >> 7));
    }
  }
};

uint32_t ZigZag8(uint32_t byte) {  // int8 -> 0..255: 0, -1, 1, -2, 2, ...
  const int v = static_cast<int8_t>(static_cast<uint8_t>(byte));
  return v >= 0 ? 2u * v : 2u * static_cast<uint32_t>(-v) - 1u;
}
uint32_t UnZigZag8(uint32_t z) { return static_cast<uint8_t>(z & 1 ? -static_cast<int>((z + 1) / 2) : z / 2); }
// Magnitude class of a zigzag value: 0, 1-2, 3-6, 7-14, 15-30, 31+.
uint32_t MagnitudeClass(uint32_t z) { return std::min<uint32_t>(std::bit_width(z + 1) - 1, 5); }
uint32_t Popcount4(uint32_t byte) { return std::min<uint32_t>(std::popcount(byte), 4); }

// The shape of a role's model: bits per symbol, contexts, whether symbols are zigzag-mapped.
struct ContextShape {
  uint32_t bits, contexts;
  bool zigzag;
};

ContextShape ShapeOf(StreamRole role, uint32_t alphabet) {
  const uint32_t bits = alphabet <= 1 ? 0 : static_cast<uint32_t>(std::bit_width(alphabet - 1));
  switch (role) {
    case StreamRole::kKinds: return {bits, 4, false};
    case StreamRole::kCodewords: return {bits, 16, false};
    case StreamRole::kMaskLow: return {bits, 5, false};
    case StreamRole::kMaskHigh: return {bits, 25, false};
    case StreamRole::kGDeltas:
    case StreamRole::kRGDeltas:
    case StreamRole::kBGDeltas: return {bits, 36, true};
  }
  return {bits, 1, false};
}

// Context of symbol i (0 .. contexts-1) from the symbols before it (`sym`,
// as stored, i.e. before zigzag) and the side streams.
uint32_t ContextOf(StreamRole role, uint32_t bits, const uint16_t* sym, size_t i, const StreamContext& c) {
  switch (role) {
    case StreamRole::kKinds:
      return (i >= 1 ? sym[i - 1] : 0u) + 2u * (i >= 2 ? sym[i - 2] : 0u);
    case StreamRole::kCodewords:
      return i >= 1 ? static_cast<uint32_t>(sym[i - 1]) >> (bits > 4 ? bits - 4 : 0) : 0u;
    case StreamRole::kMaskLow:
      return i >= 1 ? Popcount4(sym[i - 1]) : 0u;
    case StreamRole::kMaskHigh:
      return Popcount4(c.side[i]) * 5 + (i >= 1 ? Popcount4(sym[i - 1]) : 0u);
    case StreamRole::kGDeltas:
      return MagnitudeClass(i >= 1 ? ZigZag8(sym[i - 1]) : 0u) * 6 + MagnitudeClass(i >= 4 ? ZigZag8(sym[i - 4]) : 0u);
    case StreamRole::kRGDeltas:
      return MagnitudeClass(ZigZag8(c.side[i])) * 6 + MagnitudeClass(i >= 1 ? ZigZag8(sym[i - 1]) : 0u);
    case StreamRole::kBGDeltas:
      return MagnitudeClass(ZigZag8(c.side[i])) * 6 + MagnitudeClass(ZigZag8(c.side2[i]));
  }
  return 0;
}

bool SidesFit(const StreamContext& c, size_t n) {
  switch (c.role) {
    case StreamRole::kMaskHigh:
    case StreamRole::kRGDeltas: return c.side.size() == n;
    case StreamRole::kBGDeltas: return c.side.size() == n && c.side2.size() == n;
    default: return true;
  }
}

void EncodeContext(std::span<const uint16_t> symbols, uint32_t alphabet, const StreamContext& c,
                   std::vector<uint8_t>* out) {
  const ContextShape sh = ShapeOf(c.role, alphabet);
  std::vector<BitModel> models(size_t{sh.contexts} << sh.bits);
  codec::RangeEncoder enc(out);
  for (size_t i = 0; i < symbols.size(); ++i) {
    BitModel* m = &models[size_t{ContextOf(c.role, sh.bits, symbols.data(), i, c)} << sh.bits];
    const uint32_t v = sh.zigzag ? ZigZag8(symbols[i]) : symbols[i];
    uint32_t node = 1;
    for (uint32_t b = sh.bits; b-- > 0;) {
      const uint32_t bit = (v >> b) & 1;
      enc.Encode(m[node].P12(), bit != 0);
      m[node].Update(bit);
      node = 2 * node + bit;
    }
  }
  enc.Finish();
}

Status DecodeContext(const uint8_t* p, const uint8_t* end, uint32_t alphabet, const StreamContext& c,
                     std::span<uint16_t> out, const std::string& what) {
  auto bad = [&](const std::string& m) { return Status::Corruption(what + ": " + m); };
  const ContextShape sh = ShapeOf(c.role, alphabet);
  if (!SidesFit(c, out.size())) return bad("context-coded stream without its side streams");
  std::vector<BitModel> models(size_t{sh.contexts} << sh.bits);
  codec::RangeDecoder dec(std::span<const uint8_t>(p, end));
  if (end - p < 5 || !dec.StartedWell()) return bad("truncated or bad context-coded stream start");
  for (size_t i = 0; i < out.size(); ++i) {
    BitModel* m = &models[size_t{ContextOf(c.role, sh.bits, out.data(), i, c)} << sh.bits];
    uint32_t node = 1;
    for (uint32_t b = 0; b < sh.bits; ++b) {
      const uint32_t bit = dec.Decode(m[node].P12()) ? 1 : 0;
      m[node].Update(bit);
      node = 2 * node + bit;
    }
    const uint32_t v = node - (1u << sh.bits);
    const uint32_t s = sh.zigzag ? UnZigZag8(v) : v;
    if (s >= alphabet)
      return bad("symbol " + std::to_string(s) + " is outside the alphabet of " + std::to_string(alphabet));
    if (dec.Overrun() != 0) return bad("truncated context-coded data");
    out[i] = static_cast<uint16_t>(s);
  }
  if (!dec.EndedExactly()) return bad("context-coded stream does not end with its data");
  return Status::Ok();
}

}  // namespace

void EncodeStream(std::span<const uint16_t> symbols, uint32_t alphabet, std::vector<uint8_t>* out,
                  const StreamContext* context) {
  if (symbols.empty()) {
    out->push_back(kStreamRaw);
    return;
  }
  std::vector<uint64_t> count(alphabet, 0);
  for (uint16_t s : symbols) ++count[s];
  std::vector<uint32_t> f = Normalize(count, symbols.size());
  std::vector<uint32_t> start(alphabet + 1, 0);
  for (uint32_t s = 0; s < alphabet; ++s) start[s + 1] = start[s] + f[s];

  std::vector<uint8_t> coded;
  coded.push_back(kStreamRans);
  PutTable(f, &coded);
  std::vector<uint8_t> renorm;  // in emission order (reverse of decode order)
  renorm.reserve(symbols.size() * 2);
  uint32_t x = kL;
  for (size_t i = symbols.size(); i-- > 0;) {
    const uint32_t s = symbols[i], fs = f[s];
    const uint32_t x_max = ((kL >> kRansScaleBits) << 8) * fs;
    while (x >= x_max) {
      renorm.push_back(static_cast<uint8_t>(x));
      x >>= 8;
    }
    x = ((x / fs) << kRansScaleBits) + (x % fs) + start[s];
  }
  for (int i = 0; i < 4; ++i) coded.push_back(static_cast<uint8_t>(x >> (8 * i)));
  coded.insert(coded.end(), renorm.rbegin(), renorm.rend());
  // The smallest of rANS, zstd of the raw symbols (repeats that an order-0
  // coder cannot see, e.g. flat synthetic colours) and raw.
  const std::vector<uint8_t> raw = RawSymbols(symbols, alphabet);
  std::vector<uint8_t> z(1 + ZSTD_compressBound(raw.size()));
  z[0] = kStreamZstd;
  const size_t zn = ZSTD_compress(z.data() + 1, z.size() - 1, raw.data(), raw.size(), kStreamZstdLevel);
  if (!ZSTD_isError(zn)) z.resize(1 + zn);
  const std::vector<uint8_t>* best = &coded;
  if (!ZSTD_isError(zn) && z.size() < best->size()) best = &z;
  std::vector<uint8_t> cx;
  if (context != nullptr) {
    EncodeContextStream(symbols, alphabet, *context, &cx);
    if (cx.size() < best->size()) best = &cx;
  }
  if (1 + raw.size() <= best->size()) {
    out->push_back(kStreamRaw);
    out->insert(out->end(), raw.begin(), raw.end());
    return;
  }
  out->insert(out->end(), best->begin(), best->end());
}

void EncodeContextStream(std::span<const uint16_t> symbols, uint32_t alphabet, const StreamContext& context,
                         std::vector<uint8_t>* out) {
  out->push_back(kStreamContext);
  EncodeContext(symbols, alphabet, context, out);
}

Status DecodeStream(std::span<const uint8_t> bytes, uint32_t alphabet, std::span<uint16_t> out,
                    const std::string& what, const StreamContext* context) {
  auto bad = [&](const std::string& m) { return Status::Corruption(what + ": " + m); };
  if (alphabet == 0 || alphabet > kRansMaxAlphabet) return bad("alphabet size " + std::to_string(alphabet));
  if (bytes.empty()) return bad("empty stream (no method byte)");
  const uint8_t* p = bytes.data() + 1;
  const uint8_t* end = bytes.data() + bytes.size();
  const size_t n = out.size();
  const size_t raw_size = RawBytes(n, alphabet);
  if (bytes[0] == kStreamRaw) {
    if (static_cast<size_t>(end - p) != raw_size)
      return bad("raw stream has " + std::to_string(end - p) + " bytes, expected " + std::to_string(raw_size));
    return ParseRaw(p, alphabet, out, what);
  }
  if (bytes[0] == kStreamZstd) {
    const unsigned long long content = ZSTD_getFrameContentSize(p, static_cast<size_t>(end - p));
    if (content == ZSTD_CONTENTSIZE_ERROR || content == ZSTD_CONTENTSIZE_UNKNOWN)
      return bad("zstd stream is not a zstd frame with a content size");
    if (content != raw_size)
      return bad("zstd stream holds " + std::to_string(content) + " bytes, expected " + std::to_string(raw_size));
    std::vector<uint8_t> raw(raw_size);
    const size_t got = ZSTD_decompress(raw.data(), raw.size(), p, static_cast<size_t>(end - p));
    if (ZSTD_isError(got)) return bad(std::string("zstd: ") + ZSTD_getErrorName(got));
    if (got != raw_size) return bad("zstd stream decompressed to " + std::to_string(got) + " bytes");
    return ParseRaw(raw.data(), alphabet, out, what);
  }
  if (bytes[0] == kStreamContext && context != nullptr) {
    if (n == 0) return bad("context-coded stream of no symbols");
    return DecodeContext(p, end, alphabet, *context, out, what);
  }
  if (bytes[0] != kStreamRans) return bad("unknown stream method " + std::to_string(bytes[0]));
  if (n == 0) return bad("rANS stream of no symbols");
  // Frequency table.
  std::vector<uint32_t> freq(alphabet, 0), start(alphabet, 0);
  uint64_t sum = 0;
  for (uint32_t s = 0; s < alphabet;) {
    uint32_t v;
    if (!GetVarint(&p, end, &v)) return bad("truncated or bad frequency table");
    if (v > kM) return bad("frequency " + std::to_string(v) + " above 2^16");
    if (v) {
      start[s] = static_cast<uint32_t>(sum);
      freq[s++] = v;
      sum += v;
      if (sum > kM) return bad("frequencies sum above 2^16");
      continue;
    }
    uint32_t run;
    if (!GetVarint(&p, end, &run)) return bad("truncated or bad frequency table");
    if (uint64_t{s} + 1 + run > alphabet) return bad("zero run past the alphabet");
    s += 1 + run;
  }
  if (sum != kM) return bad("frequencies sum to " + std::to_string(sum) + ", not 2^16");
  std::vector<uint16_t> slot_symbol(kM);
  for (uint32_t s = 0; s < alphabet; ++s)
    std::fill_n(slot_symbol.begin() + start[s], freq[s], static_cast<uint16_t>(s));
  if (end - p < 4) return bad("truncated rANS state");
  uint32_t x = uint32_t{p[0]} | (uint32_t{p[1]} << 8) | (uint32_t{p[2]} << 16) | (uint32_t{p[3]} << 24);
  p += 4;
  if (x < kL || x >= (kL << 8)) return bad("rANS state out of range");
  for (size_t i = 0; i < n; ++i) {
    const uint32_t slot = x & (kM - 1);
    const uint32_t s = slot_symbol[slot];
    out[i] = static_cast<uint16_t>(s);
    x = freq[s] * (x >> kRansScaleBits) + slot - start[s];
    while (x < kL) {
      if (p == end) return bad("truncated rANS data");
      x = (x << 8) | *p++;
    }
  }
  if (p != end) return bad(std::to_string(end - p) + " bytes after the rANS data");
  if (x != kL) return bad("rANS final state mismatch");
  return Status::Ok();
}

}  // namespace lf::model
