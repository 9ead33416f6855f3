// Adaptive binary range coder (the LZMA construction): each bit is coded with
// a probability the coder itself keeps per context and adapts after every bit,
// so a stream needs no table. Probabilities are 12-bit (of a 0 bit), adapted
// by 1/32 of the distance to the observed bit; the range is 32-bit with byte
// renormalisation and a carry cache. Both sides are header-only and
// allocation-free per bit (the encoder appends to a vector).
//
// The coding step itself takes any 12-bit probability (Encode / Decode), so a
// caller may keep its own probability model (the 2SP's two-rate estimate,
// common/model/two_sphere_rans.cc) and still share these bytes.
//
// Stream: the bytes the encoder wrote; the decoder reads 5 bytes to start and
// one per renormalisation. Past the end of its bytes the decoder reads zeros
// and counts them (Overrun()): a well-formed stream is read exactly to its end
// (Overrun() == 0 and Position() == size), which the callers check.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace lf::codec {

inline constexpr int kRangeProbBits = 12;
inline constexpr uint16_t kRangeProbHalf = 1u << (kRangeProbBits - 1);
inline constexpr int kRangeAdaptShift = 5;

// The adaptation of Bit(): *p moves 1/32 of the way towards the observed bit.
inline void AdaptRangeProb(uint16_t* p, bool bit) {
  if (!bit)
    *p = static_cast<uint16_t>(*p + (((1u << kRangeProbBits) - *p) >> kRangeAdaptShift));
  else
    *p = static_cast<uint16_t>(*p - (*p >> kRangeAdaptShift));
}

// A probability for sparse contexts: it starts at 1/2 and moves 1 / (n + 1.5)
// of the way towards each of its first bits (n = bits seen so far: the
// Krichevsky-Trofimov running estimate, so a context seen twice already
// predicts well), from kCountingBitLimit bits on by 1 / (kCountingBitLimit +
// 1.5) (it keeps adapting). 16-bit probability of a 0; integer arithmetic only.
// The 12-bit probability it gives Encode / Decode reaches 4095 / 4096 (a
// texel of a long run costs ~0.0004 bit, against ~0.011 bit at Bit()'s floor).
inline constexpr uint32_t kCountingBitLimit = 20;
struct CountingBit {
  uint16_t p = 1u << 15;  // probability of a 0, of 2^16
  uint8_t n = 0;
  uint32_t P12() const {
    const uint32_t q = p >> 4;
    return q < 1 ? 1 : q > 4095 ? 4095 : q;
  }
  void Update(bool bit) {
    const int32_t target = bit ? 0 : 65536;
    // Truncation towards 0 keeps p inside [1, 65535].
    p = static_cast<uint16_t>(p + (target - int32_t{p}) * 2 / (2 * int32_t{n} + 3));
    if (n < kCountingBitLimit) ++n;
  }
};

class RangeEncoder {
 public:
  explicit RangeEncoder(std::vector<uint8_t>* out) : out_(out) {}

  // Codes `bit` with probability p0 / 4096 of a 0 (1 <= p0 <= 4095).
  void Encode(uint32_t p0, bool bit) {
    const uint32_t bound = (range_ >> kRangeProbBits) * p0;
    if (!bit) {
      range_ = bound;
    } else {
      low_ += bound;
      range_ -= bound;
    }
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      ShiftLow();
    }
  }
  // Codes `bit` with the adaptive probability *p (of a 0) and adapts it.
  void Bit(uint16_t* p, bool bit) {
    Encode(*p, bit);
    AdaptRangeProb(p, bit);
  }
  // Codes `bit` with the counting probability *m and updates it.
  void Bit(CountingBit* m, bool bit) {
    Encode(m->P12(), bit);
    m->Update(bit);
  }
  // A bit at probability 1/2 (no context).
  void Direct(bool bit) {
    range_ >>= 1;
    if (bit) low_ += range_;
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      ShiftLow();
    }
  }
  // Writes the final bytes; call once, then the stream is out_.
  void Finish() {
    for (int i = 0; i < 5; ++i) ShiftLow();
  }

 private:
  void ShiftLow() {
    if (static_cast<uint32_t>(low_) < 0xFF000000u || (low_ >> 32) != 0) {
      const uint8_t carry = static_cast<uint8_t>(low_ >> 32);
      uint8_t temp = cache_;
      do {
        out_->push_back(static_cast<uint8_t>(temp + carry));
        temp = 0xFF;
      } while (--cache_size_ != 0);
      cache_ = static_cast<uint8_t>(low_ >> 24);
    }
    ++cache_size_;
    low_ = (low_ & 0x00FFFFFFu) << 8;
  }

  std::vector<uint8_t>* out_;
  uint64_t low_ = 0;
  uint32_t range_ = 0xFFFFFFFFu;
  uint8_t cache_ = 0;
  uint64_t cache_size_ = 1;
};

class RangeDecoder {
 public:
  explicit RangeDecoder(std::span<const uint8_t> in) : in_(in) {
    first_ = static_cast<uint8_t>(Next());
    for (int i = 0; i < 4; ++i) code_ = (code_ << 8) | Next();
  }

  // The bit Encode(p0, bit) wrote.
  bool Decode(uint32_t p0) {
    const uint32_t bound = (range_ >> kRangeProbBits) * p0;
    bool bit;
    if (code_ < bound) {
      range_ = bound;
      bit = false;
    } else {
      code_ -= bound;
      range_ -= bound;
      bit = true;
    }
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      code_ = (code_ << 8) | Next();
    }
    return bit;
  }
  bool Bit(uint16_t* p) {
    const bool bit = Decode(*p);
    AdaptRangeProb(p, bit);
    return bit;
  }
  bool Bit(CountingBit* m) {
    const bool bit = Decode(m->P12());
    m->Update(bit);
    return bit;
  }
  bool Direct() {
    range_ >>= 1;
    bool bit = false;
    if (code_ >= range_) {
      code_ -= range_;
      bit = true;
    }
    while (range_ < (1u << 24)) {
      range_ <<= 8;
      code_ = (code_ << 8) | Next();
    }
    return bit;
  }
  size_t Position() const { return pos_; }
  size_t Overrun() const { return overrun_; }
  // The encoder's first byte is always 0 (its initial cache) and the code
  // starts inside the range: false for a stream that cannot be one of ours.
  bool StartedWell() const { return overrun_ == 0 && first_ == 0 && code_ < range_; }
  // Every byte read, none missing, the code inside the range.
  bool EndedExactly() const { return overrun_ == 0 && pos_ == in_.size() && code_ < range_; }

 private:
  uint32_t Next() {
    if (pos_ < in_.size()) return in_[pos_++];
    ++overrun_;
    return 0;
  }

  std::span<const uint8_t> in_;
  size_t pos_ = 0, overrun_ = 0;
  uint8_t first_ = 0;
  uint32_t code_ = 0;
  uint32_t range_ = 0xFFFFFFFFu;
};

}  // namespace lf::codec
