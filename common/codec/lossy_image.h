// Lossy coding of the SPP's pencil colour images: WebP (libwebp, lossy VP8)
// at a quality 1..100, with the texels the (losslessly stored) stencil leaves
// uncovered treated as don't-care (common/codec/lossy_image.cc).
//
// Blob: [u8 'W'][u8 type 5][u8 channels 3][u8 quality] then one WebP file
// (RIFF "WEBP", lossy). Before encoding, uncovered texels are filled by
// repeated averaging of their filled 4-neighbours (a smooth extension of the
// covered colours, so the DCT blocks straddling the silhouette cost few bits);
// the decoder sets them back to 0 from the stencil.
//
// The decoder takes the width and height the caller expects and refuses a blob
// whose header or WebP frame disagrees, before it allocates: Status::Corruption
// naming the problem. The encoder returns InvalidArgument for zero or oversized
// dimensions (WebP: at most 16383 per side) or a quality outside 1..100.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include "common/util/status.h"

namespace lf::codec {

inline constexpr size_t kLossyBlobHeaderSize = 4;
inline constexpr uint32_t kMaxLossySide = 16383;

// rgb: width*height*3, rows top to bottom. mask: null (every texel matters) or
// width*height bytes, 0 = uncovered (don't care). method: libwebp's speed /
// size trade-off 0..6 (6 smallest). psnr_tuned: tune for PSNR rather than
// for the eye (no spatial noise shaping, sharp RGB->YUV conversion; used by
// the SPP rate target); the blob format is the same.
StatusOr<std::vector<uint8_t>> EncodeLossyImage(const uint8_t* rgb, const uint8_t* mask, uint32_t width,
                                                uint32_t height, int quality, int method = 6,
                                                bool psnr_tuned = false);
// Decodes to width*height*3; texels with mask[i] == 0 are set to 0 (mask may be null).
// Reads either lossy blob: WebP (type 5) or AV1 (type 11, below).
StatusOr<std::vector<uint8_t>> DecodeLossyImage(std::span<const uint8_t> blob, uint32_t width,
                                                uint32_t height, const uint8_t* mask);

// Lossy AV1 still images (libaom, one intra frame, our own colour transform
// so the decoded bits do not depend on a library's YUV conversion):
// Blob: [u8 'A'][u8 type 11][u8 channels 3][u8 cq 0..63][u8 flags: bit 0
// 4:2:0 chroma (else 4:4:4)] then the AV1 temporal unit (OBUs, low-overhead
// format). RGB -> YCbCr is the full-range BT.601 (JFIF) transform in 16-bit
// fixed point, and back the same, so the decoded image is exact for any
// decoder thread count. Uncovered texels get the don't-care fill first.
// cq: libaom's constant quantiser (0 best .. 63 smallest); speed: libaom's
// cpu-used 0..9 (9 fastest). Same size limits and errors as WebP.
inline constexpr size_t kAv1BlobHeaderSize = 5;
inline constexpr int kAv1MaxCq = 63;
StatusOr<std::vector<uint8_t>> EncodeAv1Image(const uint8_t* rgb, const uint8_t* mask, uint32_t width,
                                              uint32_t height, int cq, int speed = 8, bool chroma420 = false);

// One libaom encoder for several encodes of images of one size (a quality
// search): the encoder's set-up (~10% of a 128x80 speed-7/8 encode) is paid
// once, and each Encode hands back the encoder's own reconstruction, which is
// the decoder's image bit for bit (no decode per trial). Every Encode is an
// independent key frame whose blob decodes on its own like EncodeAv1Image's.
// The bytes of an encode can depend on the encodes made before it by the same
// encoder (libaom keeps some state across key frames), so callers that need
// the same bytes for any thread count make the same sequence of encodes with
// one encoder (one per search), never one encoder per thread.
class Av1Encoder {
 public:
  // Size limits as EncodeAv1Image's.
  static StatusOr<std::unique_ptr<Av1Encoder>> Create(uint32_t width, uint32_t height, bool chroma420 = false);
  ~Av1Encoder();
  Av1Encoder(const Av1Encoder&) = delete;
  Av1Encoder& operator=(const Av1Encoder&) = delete;
  // Codes rgb (width*height*3) as it is: no don't-care fill (FillUncovered
  // it first when some texels are uncovered). decoded (optional) gets the
  // image DecodeLossyImage(blob, width, height, mask) would give.
  StatusOr<std::vector<uint8_t>> Encode(const uint8_t* rgb, int cq, int speed, std::vector<uint8_t>* decoded = nullptr,
                                        const uint8_t* mask = nullptr);

 private:
  struct Impl;
  explicit Av1Encoder(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};
// True when the blob is an AV1 blob (its first two bytes), else it is WebP's.
bool IsAv1Blob(std::span<const uint8_t> blob);

// Near-lossless predictive coding (JPEG-LS style, our own): every covered
// texel's samples predicted from already reconstructed neighbours (median edge
// detector per channel, red and blue corrected by green's reconstructed
// error), the error quantised in the loop with step 2*max_error+1 so no sample
// is off by more than max_error (1..32), symbols zigzag bytes -> one zstd frame.
// Blob: [u8 'N'][u8 type 6][u8 channels 3][u8 max_error][zstd frame of
// 3 * covered bytes]. Uncovered texels carry no symbol (the decoder needs the
// same mask) and decode to 0.
// prediction (optional, width*height*3, e.g. the parent pencil's decoded
// image warped to this one; all-zero texels mean "no prediction"): where
// present, a sample is predicted as prediction + MED of the neighbours'
// reconstructed differences from their predictions (blob type 7, and the
// decoder must be given the same prediction).
StatusOr<std::vector<uint8_t>> EncodeNearLosslessImage(const uint8_t* rgb, const uint8_t* mask, uint32_t width,
                                                       uint32_t height, int max_error, int zstd_level = 19,
                                                       const uint8_t* prediction = nullptr);
// What EncodeNearLosslessImage's blob decodes to (out: width*height*3,
// uncovered texels 0), without entropy coding it (the rate target's search).
// The arguments must be valid for EncodeNearLosslessImage.
void NearLosslessReconstruction(const uint8_t* rgb, const uint8_t* mask, uint32_t width, uint32_t height,
                                int max_error, const uint8_t* prediction, uint8_t* out);
StatusOr<std::vector<uint8_t>> DecodeNearLosslessImage(std::span<const uint8_t> blob, uint32_t width,
                                                       uint32_t height, const uint8_t* mask,
                                                       const uint8_t* prediction = nullptr);

// Lossy residual against a prediction (SPP image coding 5: a child pencil's
// image minus its parent's decoded image warped to it, common/model/spp_model.h).
// MakeLossyResidual: out = clamp(rgb - prediction + 128, 0, 255) at covered
// texels, 0 elsewhere (the residual image is then coded by EncodeLossyImage
// with the same mask). AddLossyResidual, the inverse on the decoded residual:
// out = clamp(prediction + residual - 128, 0, 255) at covered texels, 0
// elsewhere. n texels; every buffer n*3 bytes except the mask (n).
void MakeLossyResidual(const uint8_t* rgb, const uint8_t* prediction, const uint8_t* mask, size_t n, uint8_t* out);
void AddLossyResidual(const uint8_t* residual, const uint8_t* prediction, const uint8_t* mask, size_t n,
                      uint8_t* out);

// PSNR (dB) of `decoded` against `rgb` over the covered texels (mask != 0),
// 8-bit peak 255; +inf when they agree or nothing is covered.
double CoveredPsnr(const uint8_t* rgb, const uint8_t* decoded, const uint8_t* mask, size_t n);

// The don't-care fill the encoder applies (exposed for tests and the codec
// comparison): uncovered texels of rgb get the smooth extension.
void FillUncovered(uint8_t* rgb, const uint8_t* mask, uint32_t width, uint32_t height);

}  // namespace lf::codec
