// Lossless coding of the SPP's pencil images (common/codec/image_codec.cc).
//
// Every blob starts with a 16-byte header
//   [u8 'L'][u8 type][u8 channels][u8 0][u32 width][u32 height][u32 0]
// (little-endian; type 1 image, 2 residual, 3 stencil, 4 depth) followed by one
// zstd frame. Images and residuals: PNG-style per-row prediction filters (None,
// Sub, Up, Average, Paeth, picked per row by the smallest sum of |residual|),
// one filter byte before each row. Stencil: 1 bit per pixel, rows packed MSB
// first. Depth: [f32 min][f32 max] after the header, then the 16-bit quantised
// depth (0 = no depth, 1..65535 = min..max) as a high-byte and a low-byte plane,
// each row-filtered.
//
// Decoders take the width, height and channels the caller expects (from the
// model's parameters) and refuse a blob that disagrees, sizes above the limits
// or a zstd frame whose content size is not the one those imply, before they
// allocate: Status::Corruption naming the problem. Encoders return
// InvalidArgument on zero or oversized dimensions or channels outside 1..4.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "common/util/status.h"

namespace lf::codec {

inline constexpr uint32_t kMaxImageSide = 16384;
inline constexpr uint64_t kMaxImagePixels = uint64_t{1} << 26;  // 64 Mpixel
inline constexpr size_t kImageBlobHeaderSize = 16;

// 8-bit images, `channels` interleaved samples per pixel (1..4), rows top to bottom.
StatusOr<std::vector<uint8_t>> EncodeImage(const uint8_t* pixels, uint32_t width, uint32_t height,
                                           uint32_t channels, int zstd_level = 19);
StatusOr<std::vector<uint8_t>> DecodeImage(std::span<const uint8_t> blob, uint32_t width,
                                           uint32_t height, uint32_t channels);

// An image coded as its difference (mod 256) from `prediction` (same layout),
// for example the parent pencil's image warped with its depth. Lossless.
StatusOr<std::vector<uint8_t>> EncodeResidual(const uint8_t* image, const uint8_t* prediction,
                                              uint32_t width, uint32_t height, uint32_t channels,
                                              int zstd_level = 19);
StatusOr<std::vector<uint8_t>> DecodeResidual(std::span<const uint8_t> blob,
                                              const uint8_t* prediction, uint32_t width,
                                              uint32_t height, uint32_t channels);

// Stencil: mask[i] != 0 means pixel i is covered. Decodes to 0/1 bytes.
StatusOr<std::vector<uint8_t>> EncodeStencil(const uint8_t* mask, uint32_t width, uint32_t height,
                                             int zstd_level = 19);
StatusOr<std::vector<uint8_t>> DecodeStencil(std::span<const uint8_t> blob, uint32_t width,
                                             uint32_t height);

// Depth quantised to 16 bits over [min, max] of the valid pixels. A pixel is
// valid when mask is null or mask[i] != 0; valid depths must be finite (else
// InvalidArgument). Invalid pixels decode to +infinity.
struct EncodedDepth {
  std::vector<uint8_t> bytes;
  float min = 0, max = 0;
  double max_error = 0;  // largest |decoded - depth| over valid pixels
};
StatusOr<EncodedDepth> EncodeDepth(const float* depth, const uint8_t* mask, uint32_t width,
                                   uint32_t height, int zstd_level = 19);
StatusOr<std::vector<float>> DecodeDepth(std::span<const uint8_t> blob, uint32_t width,
                                         uint32_t height);

}  // namespace lf::codec
