#include "common/codec/vq.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>

#include "common/util/parallel.h"

namespace lf::codec {
namespace {

constexpr int64_t kBlock = 4096;  // points per block of a parallel sum (fixed: determinism)

uint64_t SplitMix64(uint64_t& s) {
  uint64_t z = (s += 0x9e3779b97f4a7c15ull);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

// The one decision function of the tree: used by training and encoding alike,
// so a training vector always lands in the leaf it was assigned to.
__attribute__((noinline)) bool GoRight(const float* w, float b, const float* x, uint32_t d) {
  float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  uint32_t i = 0;
  for (; i + 8 <= d; i += 8)
    for (int k = 0; k < 8; ++k) acc[k] += w[i + k] * x[i + k];
  for (; i < d; ++i) acc[i & 7] += w[i] * x[i];
  float s = ((acc[0] + acc[1]) + (acc[2] + acc[3])) + ((acc[4] + acc[5]) + (acc[6] + acc[7]));
  return s > b;
}

// Squared distance, abandoned (returning something > limit) once it exceeds limit.
inline float SqDist(const float* a, const float* b, uint32_t d, float limit) {
  float total = 0;
  uint32_t i = 0;
  for (; i + 8 <= d; i += 8) {
    float acc = 0;
    for (int k = 0; k < 8; ++k) {
      float t = a[i + k] - b[i + k];
      acc += t * t;
    }
    total += acc;
    if (total > limit) return total;
  }
  for (; i < d; ++i) {
    float t = a[i] - b[i];
    total += t * t;
  }
  return total;
}

struct Stats {
  std::vector<double> sum;
  double sumsq = 0;
  double sse = 0;
};

struct SplitResult {
  bool ok = false;
  std::vector<float> w;
  float b = 0;
  uint32_t mid = 0;  // perm[begin, mid) went left
  Stats left, right;
};

class Trainer {
 public:
  Trainer(const float* x, uint32_t d, std::vector<uint32_t>& perm, int iters)
      : x_(x), d_(d), perm_(perm), iters_(iters) {}

  const float* Point(uint32_t k) const { return x_ + size_t{perm_[k]} * d_; }

  Stats ComputeStats(uint32_t begin, uint32_t end, int threads) const {
    int64_t n = end - begin;
    int64_t blocks = (n + kBlock - 1) / kBlock;
    std::vector<std::vector<double>> sums(blocks, std::vector<double>(d_, 0.0));
    std::vector<double> sq(blocks, 0.0);
    ParallelForBlocks(n, kBlock, threads, [&](int64_t b0, int64_t b1) {
      int64_t blk = b0 / kBlock;
      auto& s = sums[blk];
      double q = 0;
      for (int64_t k = b0; k < b1; ++k) {
        const float* p = Point(begin + static_cast<uint32_t>(k));
        for (uint32_t j = 0; j < d_; ++j) {
          s[j] += p[j];
          q += double{p[j]} * p[j];
        }
      }
      sq[blk] = q;
    });
    Stats st;
    st.sum.assign(d_, 0.0);
    for (int64_t blk = 0; blk < blocks; ++blk) {
      for (uint32_t j = 0; j < d_; ++j) st.sum[j] += sums[blk][j];
      st.sumsq += sq[blk];
    }
    double m2 = 0;
    for (uint32_t j = 0; j < d_; ++j) m2 += st.sum[j] * st.sum[j];
    st.sse = n > 0 ? std::max(0.0, st.sumsq - m2 / static_cast<double>(n)) : 0.0;
    return st;
  }

  SplitResult Split(uint32_t begin, uint32_t end, const Stats& st, int threads) {
    SplitResult r;
    const uint32_t n = end - begin;
    if (n < 2 || st.sse <= 0) return r;
    const int64_t blocks = (int64_t{n} + kBlock - 1) / kBlock;
    std::vector<double> mean(d_);
    for (uint32_t j = 0; j < d_; ++j) mean[j] = st.sum[j] / n;

    // Principal axis: start on the axis of largest variance, two power iterations.
    std::vector<double> v(d_, 0.0);
    {
      std::vector<std::vector<double>> var(blocks, std::vector<double>(d_, 0.0));
      ParallelForBlocks(n, kBlock, threads, [&](int64_t b0, int64_t b1) {
        auto& vv = var[b0 / kBlock];
        for (int64_t k = b0; k < b1; ++k) {
          const float* p = Point(begin + static_cast<uint32_t>(k));
          for (uint32_t j = 0; j < d_; ++j) {
            double t = p[j] - mean[j];
            vv[j] += t * t;
          }
        }
      });
      std::vector<double> total(d_, 0.0);
      for (auto& vv : var)
        for (uint32_t j = 0; j < d_; ++j) total[j] += vv[j];
      v[std::max_element(total.begin(), total.end()) - total.begin()] = 1.0;
    }
    for (int it = 0; it < 2; ++it) {
      std::vector<std::vector<double>> part(blocks, std::vector<double>(d_, 0.0));
      ParallelForBlocks(n, kBlock, threads, [&](int64_t b0, int64_t b1) {
        auto& u = part[b0 / kBlock];
        for (int64_t k = b0; k < b1; ++k) {
          const float* p = Point(begin + static_cast<uint32_t>(k));
          double t = 0;
          for (uint32_t j = 0; j < d_; ++j) t += (p[j] - mean[j]) * v[j];
          for (uint32_t j = 0; j < d_; ++j) u[j] += (p[j] - mean[j]) * t;
        }
      });
      std::vector<double> u(d_, 0.0);
      for (auto& pu : part)
        for (uint32_t j = 0; j < d_; ++j) u[j] += pu[j];
      double norm = 0;
      for (double t : u) norm += t * t;
      norm = std::sqrt(norm);
      if (!(norm > 0)) break;
      for (uint32_t j = 0; j < d_; ++j) v[j] = u[j] / norm;
    }
    // Initial assignment: the side of the hyperplane through the mean.
    std::vector<uint8_t> side(n);
    ParallelForBlocks(n, kBlock, threads, [&](int64_t b0, int64_t b1) {
      for (int64_t k = b0; k < b1; ++k) {
        const float* p = Point(begin + static_cast<uint32_t>(k));
        double t = 0;
        for (uint32_t j = 0; j < d_; ++j) t += (p[j] - mean[j]) * v[j];
        side[k] = t > 0;
      }
    });

    r.w.assign(d_, 0.f);
    std::vector<float> wf(d_);
    for (int it = 0; it < std::max(1, iters_); ++it) {
      // Centroids of the two sides.
      std::vector<std::vector<double>> part(blocks, std::vector<double>(2 * d_ + 2, 0.0));
      ParallelForBlocks(n, kBlock, threads, [&](int64_t b0, int64_t b1) {
        auto& s = part[b0 / kBlock];
        for (int64_t k = b0; k < b1; ++k) {
          const float* p = Point(begin + static_cast<uint32_t>(k));
          size_t off = side[k] ? d_ : 0;
          for (uint32_t j = 0; j < d_; ++j) s[off + j] += p[j];
          s[2 * d_ + side[k]] += 1;
        }
      });
      std::vector<double> s(2 * d_ + 2, 0.0);
      for (auto& ps : part)
        for (size_t j = 0; j < s.size(); ++j) s[j] += ps[j];
      double c0n = s[2 * d_], c1n = s[2 * d_ + 1];
      if (c0n == 0 || c1n == 0) return r;
      double b = 0;
      for (uint32_t j = 0; j < d_; ++j) {
        double c0 = s[j] / c0n, c1 = s[d_ + j] / c1n;
        wf[j] = static_cast<float>(2 * (c1 - c0));
        b += c1 * c1 - c0 * c0;
      }
      const float bf = static_cast<float>(b);
      std::vector<int64_t> changes(blocks, 0);
      ParallelForBlocks(n, kBlock, threads, [&](int64_t b0, int64_t b1) {
        int64_t c = 0;
        for (int64_t k = b0; k < b1; ++k) {
          uint8_t s2 = GoRight(wf.data(), bf, Point(begin + static_cast<uint32_t>(k)), d_);
          c += s2 != side[k];
          side[k] = s2;
        }
        changes[b0 / kBlock] = c;
      });
      r.w = wf;
      r.b = bf;
      if (std::accumulate(changes.begin(), changes.end(), int64_t{0}) == 0) break;
    }
    // Stable partition of perm[begin, end) by side.
    std::vector<uint32_t> tmp(perm_.begin() + begin, perm_.begin() + end);
    uint32_t left = 0;
    for (uint32_t k = 0; k < n; ++k) left += side[k] == 0;
    if (left == 0 || left == n) return r;
    uint32_t li = begin, ri = begin + left;
    for (uint32_t k = 0; k < n; ++k) perm_[side[k] ? ri++ : li++] = tmp[k];
    r.mid = begin + left;
    r.left = ComputeStats(begin, r.mid, threads);
    r.right = ComputeStats(r.mid, end, threads);
    r.ok = true;
    return r;
  }

 private:
  const float* x_;
  uint32_t d_;
  std::vector<uint32_t>& perm_;
  int iters_;
};

Status CheckFinite(std::span<const float> v, const char* what) {
  for (size_t i = 0; i < v.size(); ++i)
    if (!std::isfinite(v[i]))
      return Status::InvalidArgument(std::string(what) + ": value " + std::to_string(i) +
                                     " is not finite");
  return Status::Ok();
}

}  // namespace

// ---- Training -----------------------------------------------------------------

StatusOr<VqCodebook> TrainVq(std::span<const float> vectors, uint32_t d, const VqOptions& o) {
  if (o.codebook_size == 0 || o.codebook_size > kMaxCodebookSize)
    return Status::InvalidArgument("codebook size " + std::to_string(o.codebook_size) +
                                   " outside [1, " + std::to_string(kMaxCodebookSize) + "]");
  if (d == 0 || d > kMaxVqDimension)
    return Status::InvalidArgument("VQ dimension " + std::to_string(d) + " outside [1, " +
                                   std::to_string(kMaxVqDimension) + "]");
  if (vectors.size() % d != 0)
    return Status::InvalidArgument(std::to_string(vectors.size()) +
                                   " floats are not a whole number of " + std::to_string(d) +
                                   "-dimensional vectors");
  if (vectors.empty()) return Status::InvalidArgument("no training vectors");
  if (o.max_training_vectors == 0) return Status::InvalidArgument("max_training_vectors is 0");
  if (o.refine_leaves == 0) return Status::InvalidArgument("refine_leaves is 0");
  LF_RETURN_IF_ERROR(CheckFinite(vectors, "training vectors"));
  const uint64_t total = vectors.size() / d;
  if (total > std::numeric_limits<uint32_t>::max())
    return Status::InvalidArgument("more than 2^32 training vectors");
  const int threads = ThreadCount(o.threads);

  // Seeded sample without replacement (partial Fisher-Yates), in file order.
  std::vector<float> sample;
  const float* x = vectors.data();
  uint32_t n = static_cast<uint32_t>(total);
  if (total > o.max_training_vectors) {
    n = static_cast<uint32_t>(o.max_training_vectors);
    std::vector<uint32_t> idx(total);
    std::iota(idx.begin(), idx.end(), 0u);
    uint64_t s = o.seed;
    for (uint32_t i = 0; i < n; ++i) {
      uint64_t r = static_cast<uint64_t>(
          (static_cast<unsigned __int128>(SplitMix64(s)) * (total - i)) >> 64);
      std::swap(idx[i], idx[i + r]);
    }
    idx.resize(n);
    std::sort(idx.begin(), idx.end());
    sample.resize(size_t{n} * d);
    for (uint32_t i = 0; i < n; ++i)
      std::memcpy(&sample[size_t{i} * d], x + size_t{idx[i]} * d, d * sizeof(float));
    x = sample.data();
  }

  std::vector<uint32_t> perm(n);
  std::iota(perm.begin(), perm.end(), 0u);
  Trainer tr(x, d, perm, o.lloyd_iterations);

  VqCodebook cb;
  cb.dim_ = d;
  struct Build {
    uint32_t begin, end;
    Stats st;
    bool splittable = true;
  };
  std::vector<Build> info;
  std::vector<float> means;  // per node
  auto add_node = [&](uint32_t begin, uint32_t end, Stats st, int32_t parent) {
    VqCodebook::Node nd;
    nd.parent = parent;
    cb.nodes_.push_back(nd);
    cb.w_.resize(cb.w_.size() + d, 0.f);
    for (uint32_t j = 0; j < d; ++j)
      means.push_back(static_cast<float>(st.sum[j] / std::max<uint32_t>(1, end - begin)));
    info.push_back({begin, end, std::move(st), true});
    return static_cast<int32_t>(cb.nodes_.size() - 1);
  };
  add_node(0, n, tr.ComputeStats(0, n, threads), -1);
  uint32_t leaves = 1;
  std::vector<int32_t> open = {0};  // leaves that may split
  while (leaves < o.codebook_size && !open.empty()) {
    std::sort(open.begin(), open.end(), [&](int32_t a, int32_t b) {
      if (info[a].st.sse != info[b].st.sse) return info[a].st.sse > info[b].st.sse;
      return a < b;
    });
    size_t take = std::min<size_t>(o.codebook_size - leaves, std::max<size_t>(1, open.size() / 2));
    std::vector<int32_t> batch(open.begin(), open.begin() + take);
    open.erase(open.begin(), open.begin() + take);
    std::vector<SplitResult> res(batch.size());
    if (batch.size() == 1) {
      const Build& b = info[batch[0]];
      res[0] = tr.Split(b.begin, b.end, b.st, threads);
    } else {
      ParallelFor(static_cast<int64_t>(batch.size()), threads, [&](int64_t k) {
        const Build& b = info[batch[k]];
        res[k] = tr.Split(b.begin, b.end, b.st, 1);
      }, 1);
    }
    for (size_t k = 0; k < batch.size(); ++k) {
      const int32_t id = batch[k];
      SplitResult& r = res[k];
      if (!r.ok) {
        info[id].splittable = false;
        continue;
      }
      const uint32_t begin = info[id].begin, end = info[id].end;
      int32_t l = add_node(begin, r.mid, std::move(r.left), id);
      int32_t rr = add_node(r.mid, end, std::move(r.right), id);
      cb.nodes_[id].child[0] = l;
      cb.nodes_[id].child[1] = rr;
      cb.nodes_[id].b = r.b;
      std::memcpy(&cb.w_[size_t(id) * d], r.w.data(), d * sizeof(float));
      info[id].st.sum.clear();
      ++leaves;
      for (int32_t c : {l, rr})
        if (info[c].st.sse > 0 && info[c].end - info[c].begin >= 2) open.push_back(c);
    }
  }
  // Entries in depth-first leaf order.
  cb.FinishTree();
  cb.entries_.assign(size_t{leaves} * d, 0.f);
  for (uint32_t c = 0; c < leaves; ++c)
    std::memcpy(&cb.entries_[size_t{c} * d], &means[size_t(cb.leaf_node_[c]) * d],
                d * sizeof(float));
  cb.set_refine_leaves(o.refine_leaves);
  cb.train_vectors_ = n;
  LF_ASSIGN_OR_RETURN(cb.train_mse_,
                      cb.MeanSquaredError(std::span<const float>(x, size_t{n} * d), threads));
  return cb;
}

// ---- Tree bookkeeping ---------------------------------------------------------

void VqCodebook::FinishTree() {
  leaf_node_.clear();
  if (nodes_.empty()) return;
  // Depth-first, child 0 first: leaf numbers and leaf ranges.
  std::vector<std::pair<int32_t, bool>> stack = {{0, false}};
  while (!stack.empty()) {
    auto [id, done] = stack.back();
    stack.pop_back();
    Node& nd = nodes_[id];
    if (nd.child[0] < 0) {
      nd.leaf = static_cast<int32_t>(leaf_node_.size());
      nd.first_leaf = static_cast<uint32_t>(leaf_node_.size());
      nd.leaf_count = 1;
      leaf_node_.push_back(id);
      continue;
    }
    if (done) {
      nd.first_leaf = nodes_[nd.child[0]].first_leaf;
      nd.leaf_count = nodes_[nd.child[0]].leaf_count + nodes_[nd.child[1]].leaf_count;
      continue;
    }
    stack.push_back({id, true});
    stack.push_back({nd.child[1], false});
    stack.push_back({nd.child[0], false});
  }
}

void VqCodebook::set_refine_leaves(uint32_t n) {
  refine_leaves_ = std::max<uint32_t>(1, n);
  range_first_.assign(leaf_node_.size(), 0);
  range_count_.assign(leaf_node_.size(), 1);
  for (uint32_t c = 0; c < leaf_node_.size(); ++c) {
    int32_t id = leaf_node_[c];
    while (nodes_[id].parent >= 0 && nodes_[nodes_[id].parent].leaf_count <= refine_leaves_)
      id = nodes_[id].parent;
    range_first_[c] = nodes_[id].first_leaf;
    range_count_[c] = nodes_[id].leaf_count;
  }
}

// ---- Encoding -----------------------------------------------------------------

uint16_t VqCodebook::EncodeExhaustive(const float* v) const {
  const uint32_t k = size();
  uint32_t best = 0;
  float bd = std::numeric_limits<float>::infinity();
  for (uint32_t c = 0; c < k; ++c) {
    float dd = SqDist(v, &entries_[size_t{c} * dim_], dim_, bd);
    if (dd < bd) {
      bd = dd;
      best = c;
    }
  }
  return static_cast<uint16_t>(best);
}

uint16_t VqCodebook::Encode(const float* v) const {
  if (nodes_.empty()) return EncodeExhaustive(v);
  int32_t id = 0;
  while (nodes_[id].child[0] >= 0)
    id = nodes_[id].child[GoRight(&w_[size_t(id) * dim_], nodes_[id].b, v, dim_) ? 1 : 0];
  const uint32_t leaf = static_cast<uint32_t>(nodes_[id].leaf);
  const uint32_t first = range_first_[leaf], count = range_count_[leaf];
  if (count <= 1) return static_cast<uint16_t>(leaf);
  uint32_t best = leaf;
  float bd = SqDist(v, &entries_[size_t{leaf} * dim_], dim_, std::numeric_limits<float>::infinity());
  for (uint32_t c = first; c < first + count; ++c) {
    if (c == leaf) continue;
    float dd = SqDist(v, &entries_[size_t{c} * dim_], dim_, bd);
    if (dd < bd) {
      bd = dd;
      best = c;
    }
  }
  return static_cast<uint16_t>(best);
}

void VqCodebook::Decode(uint16_t code, float* out) const {
  std::memcpy(out, &entries_[size_t{code} * dim_], dim_ * sizeof(float));
}

Status VqCodebook::EncodeAll(std::span<const float> vectors, std::span<uint16_t> codes,
                             int threads) const {
  if (size() == 0) return Status::InvalidArgument("empty codebook");
  if (vectors.size() != codes.size() * dim_)
    return Status::InvalidArgument(std::to_string(vectors.size()) + " floats for " +
                                   std::to_string(codes.size()) + " codes of dimension " +
                                   std::to_string(dim_));
  ParallelForBlocks(static_cast<int64_t>(codes.size()), 1024, threads, [&](int64_t b, int64_t e) {
    for (int64_t i = b; i < e; ++i) codes[i] = Encode(&vectors[size_t(i) * dim_]);
  });
  return Status::Ok();
}

Status VqCodebook::DecodeAll(std::span<const uint16_t> codes, std::span<float> vectors) const {
  if (vectors.size() != codes.size() * dim_)
    return Status::InvalidArgument(std::to_string(vectors.size()) + " floats for " +
                                   std::to_string(codes.size()) + " codes of dimension " +
                                   std::to_string(dim_));
  const uint32_t k = size();
  for (size_t i = 0; i < codes.size(); ++i) {
    if (codes[i] >= k)
      return Status::InvalidArgument("codeword " + std::to_string(codes[i]) + " at " +
                                     std::to_string(i) + " >= codebook size " + std::to_string(k));
    Decode(codes[i], &vectors[i * dim_]);
  }
  return Status::Ok();
}

StatusOr<double> VqCodebook::MeanSquaredError(std::span<const float> vectors, int threads) const {
  if (size() == 0) return Status::InvalidArgument("empty codebook");
  if (vectors.size() % dim_ != 0)
    return Status::InvalidArgument("vectors are not a whole number of entries");
  const int64_t n = static_cast<int64_t>(vectors.size() / dim_);
  if (n == 0) return 0.0;
  const int64_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<double> part(blocks, 0.0);
  ParallelForBlocks(n, kBlock, threads, [&](int64_t b, int64_t e) {
    double s = 0;
    for (int64_t i = b; i < e; ++i) {
      const float* v = &vectors[size_t(i) * dim_];
      const float* c = &entries_[size_t{Encode(v)} * dim_];
      for (uint32_t j = 0; j < dim_; ++j) s += double(v[j] - c[j]) * (v[j] - c[j]);
    }
    part[b / kBlock] = s;
  });
  double total = 0;
  for (double p : part) total += p;
  return total / (static_cast<double>(n) * dim_);
}

// ---- Serialisation ------------------------------------------------------------

namespace {
void PutF(std::string& s, float f) {
  uint32_t u;
  std::memcpy(&u, &f, 4);
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>(u >> (8 * i)));
}
void PutI(std::string& s, int32_t v) {
  uint32_t u = static_cast<uint32_t>(v);
  for (int i = 0; i < 4; ++i) s.push_back(static_cast<char>(u >> (8 * i)));
}
uint32_t GetU(const std::string& s, size_t at) {
  uint32_t u = 0;
  for (int i = 3; i >= 0; --i) u = (u << 8) | static_cast<uint8_t>(s[at + i]);
  return u;
}
float GetF(const std::string& s, size_t at) {
  uint32_t u = GetU(s, at);
  float f;
  std::memcpy(&f, &u, 4);
  return f;
}
}  // namespace

void VqCodebook::ToProto(lf::model::Codebook* out, bool quantize_8bit, bool include_tree,
                         const std::string& name) const {
  out->Clear();
  out->set_name(name);
  out->set_dimension(dim_);
  out->set_count(size());
  out->set_train_mse(train_mse_);
  out->set_train_vectors(train_vectors_);
  std::string data;
  if (quantize_8bit) {
    float lo = 0, hi = 0;
    if (!entries_.empty()) {
      auto [mn, mx] = std::minmax_element(entries_.begin(), entries_.end());
      lo = *mn;
      hi = *mx;
    }
    const float scale = hi > lo ? (hi - lo) / 255.f : 0.f;
    double max_err = 0;
    data.resize(entries_.size());
    for (size_t i = 0; i < entries_.size(); ++i) {
      int q = scale > 0 ? static_cast<int>(std::lround((entries_[i] - lo) / scale)) : 0;
      q = std::clamp(q, 0, 255);
      data[i] = static_cast<char>(q);
      max_err = std::max(max_err, std::fabs(double(lo + scale * q) - entries_[i]));
    }
    out->set_encoding(lf::model::Codebook::UINT8);
    out->set_offset(lo);
    out->set_scale(scale);
    out->set_quantization_max_error(max_err);
  } else {
    data.reserve(entries_.size() * 4);
    for (float f : entries_) PutF(data, f);
    out->set_encoding(lf::model::Codebook::FLOAT32);
  }
  out->set_data(std::move(data));
  if (include_tree && !nodes_.empty()) {
    // Per node: child0, child1 (i32, -1 for a leaf), then for internal nodes b and w.
    std::string t;
    PutI(t, static_cast<int32_t>(nodes_.size()));
    for (size_t i = 0; i < nodes_.size(); ++i) {
      PutI(t, nodes_[i].child[0]);
      PutI(t, nodes_[i].child[1]);
      if (nodes_[i].child[0] >= 0) {
        PutF(t, nodes_[i].b);
        for (uint32_t j = 0; j < dim_; ++j) PutF(t, w_[i * dim_ + j]);
      }
    }
    PutI(t, static_cast<int32_t>(refine_leaves_));
    out->set_tree(std::move(t));
  }
}

StatusOr<VqCodebook> VqCodebook::FromEntries(uint32_t d, std::vector<float> entries) {
  if (d == 0 || d > kMaxVqDimension)
    return Status::InvalidArgument("VQ dimension " + std::to_string(d) + " outside [1, " +
                                   std::to_string(kMaxVqDimension) + "]");
  if (entries.empty() || entries.size() % d != 0 || entries.size() / d > kMaxCodebookSize)
    return Status::InvalidArgument(std::to_string(entries.size()) +
                                   " floats are not 1 to 65536 entries of dimension " +
                                   std::to_string(d));
  LF_RETURN_IF_ERROR(CheckFinite(entries, "codebook entries"));
  VqCodebook cb;
  cb.dim_ = d;
  cb.entries_ = std::move(entries);
  return cb;
}

StatusOr<VqCodebook> VqCodebook::FromProto(const lf::model::Codebook& p) {
  const std::string where = "codebook '" + p.name() + "'";
  const uint32_t d = p.dimension(), k = p.count();
  if (d == 0 || d > kMaxVqDimension)
    return Status::Corruption(where + ": dimension " + std::to_string(d) + " outside [1, " +
                              std::to_string(kMaxVqDimension) + "]");
  if (k == 0 || k > kMaxCodebookSize)
    return Status::Corruption(where + ": count " + std::to_string(k) + " outside [1, " +
                              std::to_string(kMaxCodebookSize) + "]");
  const size_t values = size_t{d} * k;
  std::vector<float> e;
  if (p.encoding() == lf::model::Codebook::FLOAT32) {
    if (p.data().size() != values * 4)
      return Status::Corruption(where + ": " + std::to_string(p.data().size()) +
                                " data bytes, expected " + std::to_string(values * 4));
    e.resize(values);
    for (size_t i = 0; i < values; ++i) e[i] = GetF(p.data(), i * 4);
  } else if (p.encoding() == lf::model::Codebook::UINT8) {
    if (p.data().size() != values)
      return Status::Corruption(where + ": " + std::to_string(p.data().size()) +
                                " data bytes, expected " + std::to_string(values));
    if (!std::isfinite(p.offset()) || !std::isfinite(p.scale()))
      return Status::Corruption(where + ": offset or scale not finite");
    e.resize(values);
    for (size_t i = 0; i < values; ++i)
      e[i] = p.offset() + p.scale() * static_cast<uint8_t>(p.data()[i]);
  } else {
    return Status::Corruption(where + ": unknown encoding " + std::to_string(p.encoding()));
  }
  StatusOr<VqCodebook> made = FromEntries(d, std::move(e));
  if (!made.ok()) return Status::Corruption(where + ": " + made.status().message());
  VqCodebook cb = std::move(made).value();
  cb.train_mse_ = p.train_mse();
  cb.train_vectors_ = p.train_vectors();
  if (p.tree().empty()) return cb;

  const std::string& t = p.tree();
  auto bad = [&](const std::string& m) { return Status::Corruption(where + ": tree: " + m); };
  if (t.size() < 8) return bad("too short");
  const uint32_t nn = GetU(t, 0);
  if (nn != 2 * k - 1) return bad(std::to_string(nn) + " nodes for " + std::to_string(k) + " leaves");
  size_t at = 4;
  cb.nodes_.assign(nn, Node{});
  cb.w_.assign(size_t{nn} * d, 0.f);
  for (uint32_t i = 0; i < nn; ++i) {
    if (t.size() - at < 8) return bad("truncated at node " + std::to_string(i));
    int32_t c0 = static_cast<int32_t>(GetU(t, at)), c1 = static_cast<int32_t>(GetU(t, at + 4));
    at += 8;
    Node& nd = cb.nodes_[i];
    if (c0 == -1 && c1 == -1) continue;
    // Children come after their parent and each node has one parent: a tree.
    if (c0 <= static_cast<int32_t>(i) || c1 <= static_cast<int32_t>(i) ||
        c0 >= static_cast<int32_t>(nn) || c1 >= static_cast<int32_t>(nn) || c0 == c1)
      return bad("node " + std::to_string(i) + " has bad children");
    if (cb.nodes_[c0].parent >= 0 || cb.nodes_[c1].parent >= 0)
      return bad("node " + std::to_string(i) + "'s child has two parents");
    if (t.size() - at < size_t{d + 1} * 4) return bad("truncated at node " + std::to_string(i));
    nd.child[0] = c0;
    nd.child[1] = c1;
    cb.nodes_[c0].parent = static_cast<int32_t>(i);
    cb.nodes_[c1].parent = static_cast<int32_t>(i);
    nd.b = GetF(t, at);
    at += 4;
    for (uint32_t j = 0; j < d; ++j, at += 4) cb.w_[size_t{i} * d + j] = GetF(t, at);
  }
  if (t.size() - at != 4) return bad("bad length");
  for (uint32_t i = 1; i < nn; ++i)
    if (cb.nodes_[i].parent < 0) return bad("node " + std::to_string(i) + " is unreachable");
  cb.FinishTree();
  if (cb.leaf_node_.size() != k) return bad("leaf count differs from the entry count");
  cb.set_refine_leaves(std::min<uint32_t>(GetU(t, at), kMaxCodebookSize));
  return cb;
}

}  // namespace lf::codec
