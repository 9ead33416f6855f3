// Lossless coding of the SPP's pencil images (common/codec/image_codec.cc).
//
// Every blob starts with a 16-byte header
//   [u8 'L'][u8 type][u8 channels][u8 0][u32 width][u32 height][u32 0]
// (little-endian; type 1 image, 2 residual, 3 stencil, 4 depth, 8 bounded depth, 9 range-coded
// bounded depth, 10 range-coded stencil) followed by one zstd frame (types 9
// and 10: range-coded bytes, below).
// Images and residuals: PNG-style per-row prediction filters (None,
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
// The range-coded stencil (blob type 10): [u32 n] after the header, then n
// bytes of common/codec/range_coder.h, one adaptive bit per pixel in raster
// order whose context is its 10 causal neighbours (x-1..x+1 two rows up,
// x-2..x+2 one row up, x-2 and x-1 on its row; 0 outside the image; the
// JBIG template). DecodeStencil reads either type; for type 10 it refuses an
// n that disagrees with the blob or exceeds pixels / 4 + 64, and bits that do
// not end where the bytes do.
StatusOr<std::vector<uint8_t>> EncodeStencilRange(const uint8_t* mask, uint32_t width, uint32_t height);
// The stencil predicted from a coverage map (blob type 13): `coverage`
// (width*height, nonzero = covered; null: none) is what the decoder can
// rebuild before the stencil, e.g. the parent pencil's stencil warped to this
// one (common/model/spp_model.h WarpCoverage). After the header: [u8 flags]
// (bit 0: predicted from a coverage map; other bits 0), then the bytes of
// common/codec/range_coder.h to the end of the blob: one bit per pixel in
// raster order, coded with a CountingBit per context: its 4 causal neighbours
// (x-1..x+1 one row up, x-1 on its row) times the class of the coverage
// around it (StencilCoverageClass; class 0 everywhere when not predicted).
StatusOr<std::vector<uint8_t>> EncodeStencilPredicted(const uint8_t* mask, const uint8_t* coverage,
                                                      uint32_t width, uint32_t height);
// Decodes stencil types 3, 10 and 13. A type-13 blob predicted from a coverage
// map needs the encoder's map (else Corruption); the others ignore it. For
// types 10 and 13 it refuses more coded bytes than pixels / 4 + 64, and bits
// that do not end where the bytes do.
StatusOr<std::vector<uint8_t>> DecodeStencil(std::span<const uint8_t> blob, uint32_t width,
                                             uint32_t height, const uint8_t* coverage = nullptr);
// Whether a stencil blob is of type 13 and predicted from a coverage map (its
// decoder needs the map); false for anything else.
bool StencilBlobPredicted(std::span<const uint8_t> blob);
// The coverage class of pixel (x, y) of type 13 (0..7): whether the map covers
// it, and how many of its 3x3 neighbourhood (and, when none, of its 5x5) do:
// uncovered with 0 / 0 in 5x5, 0 / some in 5x5, 1..3, 4..8 covered around it
// -> 0, 1, 2, 3; covered with 1..3, 4..6, 7..8, all 9 covered -> 4, 5, 6, 7.
// `classes` gets width*height classes.
void StencilCoverageClasses(const uint8_t* coverage, uint32_t width, uint32_t height,
                            std::vector<uint8_t>* classes);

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
// Decodes any depth coding: the 16-bit blob above (type 4; mask unused) or
// the bounded blobs below (types 8, 9, 12; mask required, the same the
// encoder had; type 12 also needs the encoder's prediction, else Corruption).
StatusOr<std::vector<float>> DecodeDepth(std::span<const uint8_t> blob, uint32_t width,
                                         uint32_t height, const uint8_t* mask = nullptr,
                                         const float* prediction = nullptr);

// Bounded-error depth (blob type 8): no valid pixel's decoded depth is off by
// more than max_error (> 0, same units as the depth). Each valid depth is
// rounded to a fine grid u = round((depth - lo) / fine) in [0, umax], lo the
// smallest valid depth and fine = 2 * max_error / 17 (less 2^-10 of it, a
// margin for float rounding), and coded by DPCM with the quantiser in the
// loop: predicted from the reconstructed left, upper and upper-left
// neighbours as a + b - c (exact on planes; the available neighbour on the
// first row and column; umax / 2 for the first pixel), clamped to [0, umax],
// the difference quantised with step 17 fine units (so the reconstruction is
// within 8 + 0.5 fine units = max_error) and stored as a zigzag symbol (one
// byte below 255; 255 then u32 otherwise). On smooth surfaces the in-loop
// quantiser keeps almost every symbol 0. Invalid pixels carry no symbol;
// their reconstruction is the prediction (the predictor runs on through
// holes), and they decode to +infinity. Layout after the 16-byte header:
// [f64 lo][f64 fine][u32 umax][u32 symbol bytes] then one zstd frame of the
// symbol bytes; depth = lo + reconstruction * fine. The decoder needs the mask
// (the losslessly stored stencil) and refuses non-finite or out-of-range
// lo/fine, umax above 2^24, a symbol count outside covered..5 * covered, a
// frame whose content size disagrees, symbols that run out or are left over,
// and reconstructions outside [-8, umax + 8]: Status::Corruption.
inline constexpr double kMaxBoundedDepthSteps = 16777216.0;  // 2^24
//
// Blob type 9 (depth coding 2) is the same loop, reconstruction and extra
// header with the symbols range coded (common/codec/range_coder.h) instead of
// zstd-packed: u32 symbol bytes is then the number of range-coded bytes, which
// are the rest of the blob. A symbol q is a zero flag whose adaptive context is
// the pass (the stride-8 grid; the diagonal and the axial pass of s = 4, 2, 1)
// times the class of the neighbours the prediction used (all covered and
// spanning < 1, < 4 or >= 4 quantiser steps; some covered; none), then for
// q != 0 a sign (context: pass) and |q| - 1 in 12 unary bins (context: bin,
// pass group: the grid, s = 4 and 2, s = 1; class group: all covered
// or not)
// continued by an Exp-Golomb code. The decoder also refuses a byte count that
// disagrees with the blob, more than 5 * covered + 16 bytes, magnitudes of 2^40
// or more, and symbols that do not end where the bytes do.
//
// Blob type 12 (depth coding 3) is type 9 with a prediction from outside (the
// parent pencil's decoded depth warped to this one, common/model/spp_model.h
// WarpDepth): prediction[k] (+inf or NaN where there is none) is put on the
// fine grid (round((prediction - lo) / fine), clamped to [0, umax]), and every
// covered texel that has one is predicted by it instead of its neighbours'
// mean, its zero flag in one of 3 more classes (the prediction differs from
// the neighbours' by < 1, < 4, >= 4 quantiser steps; per pass) and its
// magnitude in a third class group. The same header, bound and checks as
// type 9; the decoder needs the same prediction the encoder had.
// coding: 1 (type 8), 2 (type 9) or 3 (type 12, prediction required).
StatusOr<EncodedDepth> EncodeDepthBounded(const float* depth, const uint8_t* mask, uint32_t width,
                                          uint32_t height, double max_error, int zstd_level = 19,
                                          int coding = 1, const float* prediction = nullptr);
// 0 for a 16-bit depth blob (type 4), 1 for a bounded one (type 8), 2 for a
// range-coded bounded one (type 9), 3 for a warp-predicted one (type 12), -1
// otherwise.
int DepthBlobCoding(std::span<const uint8_t> blob);

}  // namespace lf::codec
