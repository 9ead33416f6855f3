// Vector quantisation: trains a codebook of up to 65,536 D-dimensional float
// entries (16-bit codewords), encodes vectors to codewords and decodes them.
//
// The codebook is the leaf set of a tree-structured VQ grown greedily: the leaf
// with the largest squared error (SSE) is split in two by 2-means (principal-axis
// start, Lloyd iterations, hyperplane decision), until the requested size is
// reached or no leaf can be split (every leaf holds identical vectors). Splits
// run in rounds (the top half of the leaves by SSE, or fewer when the size limit
// is near) so rounds can run in parallel; the rounds, the training sample and the
// block-wise sums do not depend on the thread count, so a seed gives the same
// codebook on any machine with any number of threads.
//
// Encoding descends the tree (one D-dimensional dot product per level), then
// searches every leaf under the highest ancestor with at most `refine_leaves`
// leaves (leaves are numbered in depth-first order, so that is a contiguous
// range) with partial-distance elimination. refine_leaves = 1 is pure TSVQ;
// a codebook without a tree (FromEntries, or loaded without one) searches
// exhaustively. Training vectors that are the only distinct vector of their leaf
// are reproduced exactly.
//
// Codebooks serialise into lf.model.Codebook (model_header.proto), as float32 or
// as 8-bit entries (value = offset + scale * q; the largest error is recorded).
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/codec/model_header.pb.h"
#include "common/util/status.h"

namespace lf::codec {

inline constexpr uint32_t kMaxCodebookSize = 65536;
inline constexpr uint32_t kMaxVqDimension = 1024;

struct VqOptions {
  uint32_t codebook_size = 4096;             // 1 .. 65536
  uint64_t seed = 1;                         // picks the training sample
  uint64_t max_training_vectors = 1u << 18;  // a seeded sample when there are more
  int lloyd_iterations = 8;                  // per split
  uint32_t refine_leaves = 16;               // encoder's local search (1 = pure tree)
  int threads = 0;                           // 0: all cores
};

class VqCodebook {
 public:
  VqCodebook() = default;

  // A codebook from entries alone (exhaustive-search encoder).
  static StatusOr<VqCodebook> FromEntries(uint32_t dimension, std::vector<float> entries);
  // Loads a serialised codebook (uses its tree when present).
  static StatusOr<VqCodebook> FromProto(const lf::model::Codebook& proto);

  uint32_t dimension() const { return dim_; }
  uint32_t size() const { return dim_ ? static_cast<uint32_t>(entries_.size() / dim_) : 0; }
  const std::vector<float>& entries() const { return entries_; }
  std::span<const float> entry(uint32_t code) const {
    return {entries_.data() + size_t{code} * dim_, dim_};
  }
  bool has_tree() const { return !nodes_.empty(); }
  double train_mse() const { return train_mse_; }  // per component, on the training sample
  uint64_t train_vectors() const { return train_vectors_; }
  uint32_t refine_leaves() const { return refine_leaves_; }
  void set_refine_leaves(uint32_t n);  // recomputes the search ranges

  // REQUIRES: v has dimension() floats, size() > 0.
  uint16_t Encode(const float* v) const;
  uint16_t EncodeExhaustive(const float* v) const;
  void Decode(uint16_t code, float* out) const;

  // vectors.size() == codes.size() * dimension(); codes < size() when decoding.
  Status EncodeAll(std::span<const float> vectors, std::span<uint16_t> codes, int threads = 0) const;
  Status DecodeAll(std::span<const uint16_t> codes, std::span<float> vectors) const;
  // Mean squared error per component of encoding then decoding `vectors`.
  StatusOr<double> MeanSquaredError(std::span<const float> vectors, int threads = 0) const;

  // quantize_8bit: entries as bytes (the error goes in quantization_max_error).
  // include_tree: keep the encoder tree (needed only to encode more vectors later).
  void ToProto(lf::model::Codebook* out, bool quantize_8bit, bool include_tree,
               const std::string& name = "") const;

 private:
  friend StatusOr<VqCodebook> TrainVq(std::span<const float>, uint32_t, const VqOptions&);
  struct Node {                  // internal: child[0]/[1] >= 0; leaf: leaf >= 0
    int32_t child[2] = {-1, -1};
    int32_t parent = -1;
    int32_t leaf = -1;           // codeword of a leaf
    float b = 0;                 // go to child[1] iff dot(w, x) > b
    uint32_t first_leaf = 0, leaf_count = 0;
  };
  void FinishTree();  // leaf numbering, ranges, search ranges

  uint32_t dim_ = 0;
  std::vector<float> entries_;     // size() * dim_
  std::vector<Node> nodes_;        // nodes_[0] is the root (when has_tree())
  std::vector<float> w_;           // nodes_.size() * dim_ (zeros for leaves)
  std::vector<int32_t> leaf_node_; // codeword -> node
  std::vector<uint32_t> range_first_, range_count_;  // per codeword: leaves searched
  uint32_t refine_leaves_ = 16;
  double train_mse_ = 0;
  uint64_t train_vectors_ = 0;
};

// Trains a codebook on `vectors` (n * dimension floats). InvalidArgument on a
// size of 0 or above 65,536, a dimension of 0 or above kMaxVqDimension, a
// vectors size not a multiple of the dimension, no vectors, or NaN/inf values.
// The result may hold fewer entries than asked when there are fewer distinct vectors.
StatusOr<VqCodebook> TrainVq(std::span<const float> vectors, uint32_t dimension,
                             const VqOptions& options);

}  // namespace lf::codec
