// Sphere-plane (SPP) light-field model: the pencil hierarchy, its per-pencil
// images, and the chunk codec that stores one pencil per model-file chunk.
//
// Coordinates. Unit-sphere coordinates (common/acquire/scene.h). A pencil is a
// patch of the SPP generator (common/geometry/sphere.h: icosahedron, 20 faces,
// 4 children per level); its direction d = Centre(corners) is the direction
// the light-field lines travel, from the object TOWARDS the viewer. An eye ray
// r (from the eye into the scene) belongs to the pencil containing -r.
// Each pencil has a right-handed orthonormal frame (axis_s, axis_t, d) with
// axis_s x axis_t = d, and plane coordinates of a point X:
//     s = X . axis_s,  t = X . axis_t,  z = X . d  (depth, towards the viewer).
// Texel (i, j) (i < width, j < height, row-major, j = 0 first) has its centre
// at s = s0 + (i + 0.5) texel, t = t0 + (j + 0.5) texel. The image is the
// orthographic view along -d of the part of the scene with z <= layer z_start.
//
// Hierarchy. The centre child (slot 0) keeps its parent's direction, frame and
// image, so only the 20 roots and the corner children (slots 1..3) own an
// image and a chunk: each split adds 3 images. A pencil is split when all
// three of its corner children are present (a progressive prefix may hold only
// some of them; then the parent is drawn as a leaf).
//
// Proxy geometry (for rendering without depth correction and for warping):
// per layer a plane z = fit[0] + fit[1] s + fit[2] t (all zero for the centre
// plane option). Depth maps (plane options depth and multi) hold z per covered
// texel; the stencil (1 = covered) is always stored losslessly.
//
// Chunk payload: the byte layout, the image codings 0..6 and the depth and
// stencil codings are specified in SPP_FORMAT.md beside this header.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include <glm/glm.hpp>

#include "common/codec/model_file.h"
#include "common/geometry/patch_id.h"
#include "common/geometry/sphere.h"
#include "common/model/spp.pb.h"
#include "common/util/status.h"

namespace lf::model {

inline constexpr uint32_t kSppChunkMagic = 0x43505053;  // "SPPC" little-endian
inline constexpr uint32_t kSppChunkVersion = 1;
inline constexpr uint32_t kSppMaxLayers = 16;
inline constexpr uint32_t kSppMaxResolution = 4096;
inline constexpr int kSppMaxLevel = 10;
inline constexpr size_t kSppChunkFixedSize = 8 + 8 + 6 * 8 + 8;  // bytes before the first layer

enum class SppPlane { kCenter = 1, kFit = 2, kDepth = 3, kMulti = 4 };
const char* SppPlaneName(SppPlane p);  // "center", "fit", "depth", "multi"
std::optional<SppPlane> ParseSppPlane(std::string_view name);
// Depth maps are stored for the depth and multi options.
inline bool SppPlaneHasDepth(SppPlane p) { return p == SppPlane::kDepth || p == SppPlane::kMulti; }

struct SppFrame {
  glm::dvec3 dir{0, 0, 1}, axis_s{1, 0, 0}, axis_t{0, 1, 0};
  double s0 = 0, t0 = 0, texel = 1;
  uint32_t width = 0, height = 0;
  size_t texels() const { return static_cast<size_t>(width) * height; }
};

struct SppLayer {
  double z_start = 0;  // rays of the orthographic render start at this depth
  std::array<double, 3> fit{0, 0, 0};
  std::vector<uint8_t> rgb;      // width*height*3, sRGB 8-bit
  std::vector<uint8_t> stencil;  // width*height, 0/1
  std::vector<float> depth;      // width*height (z; +inf uncovered), empty without depth
  double ProxyZ(double s, double t) const { return fit[0] + fit[1] * s + fit[2] * t; }
};

struct SppPencil {
  geometry::PatchId id;
  SppFrame frame;
  std::vector<SppLayer> layers;
};

// Sizes produced while coding one chunk (build statistics).
struct SppChunkStats {
  uint64_t raw = 0;            // uncompressed: 3 B/texel rgb + 1 bit stencil + 2 B depth
  uint64_t stencil = 0;        // stencil blobs
  uint64_t depth = 0;          // depth blobs
  uint64_t image_predictive = 0;  // image blobs coded on their own
  uint64_t image_residual = 0;    // image blobs coded against the warped parent (0 if not tried)
  uint64_t image_chosen = 0;      // what was stored (the smaller; the WebP blob when lossy)
  uint64_t image_lossy = 0;       // lossy image blobs, WebP or AV1 (0 when lossless)
  uint64_t image_av1 = 0;         // of which AV1 blobs (codings 2 and 5 of the rate target)
  uint64_t residual_layers = 0;   // layers stored as residuals (codings 1, 4, 5, 6)
  std::array<uint64_t, 7> coding_layers{};  // layers stored with each image coding 0..6
  uint64_t chunk = 0;             // the whole payload
  double depth_max_error = 0;     // largest |decoded - true| depth
  // Depth codings: 0 lossless 16-bit (blob type 4), 1 bounded (type 8), 2
  // bounded and range coded (type 9), 3 the same predicted from the parent's
  // warped depth (type 12).
  std::array<uint64_t, 4> depth_coding_bytes{};
  std::array<uint64_t, 4> depth_coding_layers{};
  // Layers per depth bound of kSppDepthLadder (index 0: lossless).
  std::array<uint64_t, 6> depth_error_layers{};
  int webp_quality = 0;  // rate target: layer 0's search quality (64 - AV1 cq; codings 2, 5), else 0
};

// Depth bounds (texels along the pencil's direction) the rate target chooses
// from per layer; 0 is lossless.
inline constexpr std::array<double, 6> kSppDepthLadder = {0, 0.5, 1, 2, 4, 8};
inline constexpr double kSppMaxDepthError = 8;   // --depth-max-error upper limit (texels)
inline constexpr double kSppDepthAuto = -1;      // EncodeSppChunk: the rate target chooses
// Share of the target's squared error the rate target gives the depth (the
// colour gets the rest): see ChooseDepthError in spp_model.cc.
inline constexpr double kSppDepthErrorShare = 0.25;
inline constexpr double kSppDepthShiftFloor = 0.5;  // texels of sideways shift always allowed
// The rate target codes each image's colour to (its share of) the target less
// an allowance: the rendered image blends several pencils' texels (the
// linear-large kernel: 3 pencils x 4 texels), which averages their coding
// errors, so the target is met by the rendered result with less per-image
// colour. Images that other images are predicted from (parents) get the
// smaller kSppParentColourBlendDb: their coding error is also in their
// children's prediction, and a better parent makes the children's residuals
// cheaper (docs/spp-compression.md: measured on the textured truck, level 3).
inline constexpr double kSppColourBlendDb = 4.0;
inline constexpr double kSppParentColourBlendDb = 1.0;
inline constexpr double kSppMaxColourBlendDb = 10.0;

// The direction of a pencil: geometry::Centre of its corners.
glm::dvec3 SppDirection(geometry::PatchId id);

// The warp prediction of `child`'s layer image from `parent`'s layer image:
// every covered child texel's surface point (from the child's depth, else its
// proxy plane) projected into the parent's frame and sampled at the nearest
// texel (sharp edges survive; bilinear blurs them and the residual pays).
// Texels uncovered in the child, or landing on an uncovered parent texel,
// predict 0. out: width*height*3.
void WarpPrediction(const SppPencil& parent, int layer, const SppFrame& child_frame,
                    const SppLayer& child_layer, uint8_t* out);

// The warp prediction of image codings 5 and 6, for lossy coding: like
// WarpPrediction, but (1) a point the parent's depth map shows hidden behind a
// nearer surface (parent depth > the point's depth along the parent's
// direction + 2 parent texels) is not predicted; (2) the parent is sampled
// bilinearly over those of the 4 nearest texels that are covered and within 2
// texels of the nearest one's depth (no blending across silhouettes); (3) the
// texels left unpredicted (uncovered in the child, hidden, or uncovered in the
// parent) get the smooth extension of the predicted ones
// (codec::FillUncovered), so every texel has a prediction. Measured on Wuson,
// level 2, 128 texels, --target-psnr 38: colour 491,142 B with the plain
// nearest-texel warp, 444,737 B with (1) and (2). out: width*height*3.
void WarpPredictionDense(const SppPencil& parent, int layer, const SppFrame& child_frame,
                         const SppLayer& child_layer, uint8_t* out);

// The prediction of depth coding 3 (common/codec/image_codec.h, blob type
// 12): `parent`'s decoded layer depth warped to the child. Every covered
// parent texel's surface point is projected into the child's frame and lands
// on the nearest child texel; where several land, the nearest to the viewer
// (largest z) wins; child texels uncovered in `child_stencil` or hit by none
// get +inf. out: child width*height depths along the child's direction.
void WarpDepth(const SppPencil& parent, int layer, const SppFrame& child_frame, const uint8_t* child_stencil,
               float* out);

// The prediction of the stencil coding of children (common/codec/image_codec.h,
// blob type 13): `parent`'s layer stencil warped to the child without the
// child's depth (which is decoded after the stencil). Each covered parent
// texel is sampled at 3x3 points spread over it, each point lifted to the
// surface by the parent's decoded depth (its proxy plane without depth) and
// projected into the child's frame; the child texel nearest to it gets 1 (the
// samples close the gaps a texel-to-texel splat leaves when the parent's
// texels are the larger ones). Every other texel gets 0. out: child
// width*height.
void WarpCoverage(const SppPencil& parent, int layer, const SppFrame& child_frame, uint8_t* out);

// Encodes one pencil. `parent` is the image-owning node whose image the
// pencil's parent shows (needed when warp is true and the pencil is not a
// root). Stencil texels are forced consistent: rgb of uncovered texels must be
// 0 (InvalidArgument otherwise). quality 0: lossless (image coding 0 or 1);
// 1..100: every image lossy WebP at that quality (coding 2; no warp residual,
// since the decoder's parent image is no longer the encoder's), stencil and
// depth as in the lossless case. max_error 1..32 (quality must then be 0):
// every image near-lossless (coding 3, or 4 against the warped parent when warp
// is on and it is smaller; `parent` must then be the parent as DECODED), no
// sample off by more than max_error. target_psnr > 0 (quality and max_error
// must then be 0; kSppMinTargetPsnr..kSppMaxTargetPsnr): a rate target, every
// image stored with the cheapest coding whose PSNR over its covered texels is
// at least target_psnr: skip (6) or lossy residual (5) or near-lossless
// against the warped parent (4) for children when warp is on (`parent` as
// DECODED), WebP (2) or near-lossless (3) on its own, lossless (0/1) when no
// lossy coding reaches the target.
// depth_error (texels along the pencil's direction, 0..kSppMaxDepthError):
// 0 stores depth losslessly at 16 bits (blob type 4), > 0 with the bounded
// coder (type 8, no covered texel off by more than depth_error * texel);
// kSppDepthAuto (only with target_psnr) chooses the bound per layer from
// kSppDepthLadder so that the parallax error the depth error causes plus the
// colour error stays within the target (ChooseDepthError).
// quality_hint (rate target): the parent's SppChunkStats::webp_quality, where
// the WebP quality search starts (0: none). The bytes depend on it, so a
// deterministic build passes the same hint for any thread count.
// The stencil is stencil blob type 13, predicted from the parent's
// WarpCoverage for children when warp is on and the decoder's parent depth is
// known here: without depth, or with --max-error, a target PSNR or bounded
// depth (`parent` as DECODED); not predicted otherwise.
// recon (optional): receives the pencil exactly as DecodeSppChunk will decode
// the payload (from the encoder's own reconstructions where it has them).
// colour_blend_db (rate target, 0..kSppMaxColourBlendDb): the colour's
// allowance for the renderer's blending (kSppColourBlendDb for images no
// other image is predicted from, kSppParentColourBlendDb for parents).
StatusOr<std::vector<uint8_t>> EncodeSppChunk(const SppPencil& pencil, const SppPencil* parent,
                                              bool has_depth, bool warp, int zstd_level,
                                              SppChunkStats* stats, int quality = 0, int max_error = 0,
                                              double target_psnr = 0, double depth_error = 0,
                                              int quality_hint = 0, SppPencil* recon = nullptr,
                                              double colour_blend_db = kSppColourBlendDb);
inline constexpr double kSppMinTargetPsnr = 20;
inline constexpr double kSppMaxTargetPsnr = 60;

// Decodes one chunk. `expected` is the id the chunk table names; `layers` and
// `has_depth` come from the model's params; `max_side` bounds width/height;
// `parent` as for the encoder (required if the chunk is residual-coded).
// Errors are Corruption naming the pencil and the field.
StatusOr<SppPencil> DecodeSppChunk(std::span<const uint8_t> payload, geometry::PatchId expected,
                                   uint32_t layers, bool has_depth, uint32_t max_side,
                                   const SppPencil* parent);

// A full or partial (progressive) SPP model: the header, and the pencils
// received so far. Not thread-safe for writing; readers of a const model may
// run concurrently.
class SppModel {
 public:
  // Parses a serialized ModelHeader of kind SPP and its SppParams.
  static StatusOr<SppModel> FromHeader(std::span<const uint8_t> header_message);
  // Every chunk of a model file (chunk CRCs checked).
  static StatusOr<SppModel> Load(const std::string& path);
  // The first `max_chunks` chunks of an open file (a progressive prefix).
  static StatusOr<SppModel> FromReader(const codec::ModelReader& reader, size_t max_chunks = SIZE_MAX);

  // Adds one decompressed chunk. Chunks must arrive parent before child (the
  // file's level order guarantees it). Errors: InvalidArgument for a
  // duplicate or an orphan (parent not received), Corruption for bad bytes.
  Status AddChunk(const codec::ChunkInfo& info, std::span<const uint8_t> raw);

  const ModelHeader& header() const { return header_; }
  const SppParams& params() const { return params_; }
  SppPlane plane() const { return static_cast<SppPlane>(params_.plane()); }
  bool has_depth() const { return SppPlaneHasDepth(plane()); }
  glm::vec3 background() const { return {params_.background_r(), params_.background_g(), params_.background_b()}; }

  size_t pencil_count() const { return pencils_.size(); }
  const SppPencil& pencil(size_t i) const { return pencils_[i]; }
  const std::vector<SppPencil>& pencils() const { return pencils_; }
  // Deepest level of any received pencil.
  int max_level() const { return max_level_; }
  // Index of the pencil owning `id`'s image: id itself, or for a centre child
  // its nearest ancestor through centre slots. -1 if not received.
  int ImageOf(geometry::PatchId id) const;
  // True when all three corner children of `id` were received.
  bool IsSplit(geometry::PatchId id) const;
  // The deepest received node on the way from the root to `id` (a node is
  // received when its parent is split, or it is a root with an image).
  // None() if even the root is missing.
  geometry::PatchId Resolve(geometry::PatchId id) const;
  // Leaf pencils (unsplit received nodes).
  uint64_t LeafCount() const;

 private:
  int Direct(geometry::PatchId id) const {
    auto it = index_.find(id.id());
    return it == index_.end() ? -1 : it->second;
  }
  ModelHeader header_;
  SppParams params_;
  std::vector<SppPencil> pencils_;
  std::unordered_map<uint64_t, int> index_;
  int max_level_ = -1;
};

// Largest angular radius (degrees) of the SPP pencils of `level` (exhaustive).
double SppAngularBoundDeg(int level);

}  // namespace lf::model
