#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "common/codec/vq.h"
#include "tests/codec/vq_blocks.h"

namespace lf::codec {
namespace {

TEST(Vq, ReproducesDistinctVectorsExactly) {
  auto distinct = Blocks(200, 1);
  std::vector<float> v;
  for (int rep = 0; rep < 5; ++rep) v.insert(v.end(), distinct.begin(), distinct.end());
  VqOptions o;
  o.codebook_size = 256;
  auto cb = TrainVq(v, 48, o);
  ASSERT_TRUE(cb.ok()) << cb.status().ToString();
  EXPECT_EQ(cb->size(), 200u);  // no more entries than distinct vectors
  EXPECT_EQ(cb->train_mse(), 0.0);
  std::vector<uint16_t> codes(1000);
  ASSERT_TRUE(cb->EncodeAll(v, codes).ok());
  std::vector<float> back(v.size());
  ASSERT_TRUE(cb->DecodeAll(codes, back).ok());
  EXPECT_EQ(back, v);
  // Pure tree descent reproduces them too.
  cb->set_refine_leaves(1);
  for (size_t i = 0; i < 200; ++i) EXPECT_EQ(cb->Encode(&v[i * 48]), codes[i]);
  // Exactly 200 distinct vectors and a codebook of exactly 200.
  o.codebook_size = 200;
  auto cb2 = TrainVq(v, 48, o);
  ASSERT_TRUE(cb2.ok());
  EXPECT_EQ(cb2->size(), 200u);
  EXPECT_EQ(cb2->train_mse(), 0.0);
}

TEST(Vq, DistortionFallsAsTheCodebookGrows) {
  auto v = Blocks(20000, 2);
  double last = INFINITY;
  for (uint32_t k : {1u, 8u, 64u, 512u, 4096u}) {
    VqOptions o;
    o.codebook_size = k;
    auto cb = TrainVq(v, 48, o);
    ASSERT_TRUE(cb.ok());
    EXPECT_EQ(cb->size(), k);
    auto mse = cb->MeanSquaredError(v);
    ASSERT_TRUE(mse.ok());
    EXPECT_LT(*mse, last) << k;
    last = *mse;
  }
}

TEST(Vq, RefinementNeverWorseThanTreeAndExhaustiveIsBest) {
  auto v = Blocks(20000, 3);
  auto test = Blocks(3000, 4);
  VqOptions o;
  o.codebook_size = 1024;
  auto cb = TrainVq(v, 48, o);
  ASSERT_TRUE(cb.ok());
  auto err = [&](auto encode) {
    double s = 0;
    for (size_t i = 0; i < 3000; ++i) {
      auto e = cb->entry(encode(&test[i * 48]));
      for (int j = 0; j < 48; ++j) s += double(test[i * 48 + j] - e[j]) * (test[i * 48 + j] - e[j]);
    }
    return s;
  };
  cb->set_refine_leaves(1);
  double tree = err([&](const float* x) { return cb->Encode(x); });
  cb->set_refine_leaves(32);
  double refined = err([&](const float* x) { return cb->Encode(x); });
  double full = err([&](const float* x) { return cb->EncodeExhaustive(x); });
  EXPECT_LE(refined, tree);
  EXPECT_LE(full, refined * (1 + 1e-6));
}

TEST(Vq, DeterministicWhateverTheThreadCount) {
  auto v = Blocks(30000, 5);
  VqOptions o;
  o.codebook_size = 2000;
  o.max_training_vectors = 20000;  // exercises the seeded sample
  o.threads = 1;
  auto a = TrainVq(v, 48, o);
  o.threads = 2;
  auto b = TrainVq(v, 48, o);
  o.threads = 5;
  auto c = TrainVq(v, 48, o);
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(a->entries(), b->entries());
  EXPECT_EQ(a->entries(), c->entries());
  std::vector<uint16_t> ca(30000), cc(30000);
  ASSERT_TRUE(a->EncodeAll(v, ca, 1).ok());
  ASSERT_TRUE(c->EncodeAll(v, cc, 3).ok());
  EXPECT_EQ(ca, cc);
  o.seed = 2;
  auto d = TrainVq(v, 48, o);
  ASSERT_TRUE(d.ok());
  EXPECT_NE(a->entries(), d->entries());
}

TEST(Vq, BadArguments) {
  auto v = Blocks(10, 6);
  VqOptions o;
  o.codebook_size = 0;
  EXPECT_EQ(TrainVq(v, 48, o).status().ToString(), "InvalidArgument: codebook size 0 outside [1, 65536]");
  o.codebook_size = 65537;
  EXPECT_EQ(TrainVq(v, 48, o).status().ToString(),
            "InvalidArgument: codebook size 65537 outside [1, 65536]");
  o.codebook_size = 65536;  // the largest is fine
  EXPECT_TRUE(TrainVq(v, 48, o).ok());
  o.codebook_size = 4;
  EXPECT_EQ(TrainVq(v, 47, o).status().ToString(),
            "InvalidArgument: 480 floats are not a whole number of 47-dimensional vectors");
  EXPECT_EQ(TrainVq(v, 0, o).status().code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(TrainVq({}, 48, o).status().ToString(), "InvalidArgument: no training vectors");
  auto nan = v;
  nan[7] = NAN;
  EXPECT_EQ(TrainVq(nan, 48, o).status().ToString(),
            "InvalidArgument: training vectors: value 7 is not finite");
  nan[7] = INFINITY;
  EXPECT_EQ(TrainVq(nan, 48, o).status().code(), Status::Code::kInvalidArgument);
  auto cb = TrainVq(v, 48, o);
  ASSERT_TRUE(cb.ok());
  std::vector<uint16_t> codes(3);
  EXPECT_EQ(cb->EncodeAll(v, codes).code(), Status::Code::kInvalidArgument);
  std::vector<uint16_t> big = {0, 4};
  std::vector<float> out(96);
  EXPECT_EQ(cb->DecodeAll(big, out).ToString(),
            "InvalidArgument: codeword 4 at 1 >= codebook size 4");
}

TEST(Vq, ProtoRoundTrip) {
  auto v = Blocks(5000, 7);
  VqOptions o;
  o.codebook_size = 300;
  auto cb = TrainVq(v, 48, o);
  ASSERT_TRUE(cb.ok());
  std::vector<uint16_t> codes(5000), codes2(5000);
  ASSERT_TRUE(cb->EncodeAll(v, codes).ok());

  lf::model::Codebook p;
  cb->ToProto(&p, false, true, "blocks");
  auto f = VqCodebook::FromProto(p);
  ASSERT_TRUE(f.ok()) << f.status().ToString();
  EXPECT_EQ(f->entries(), cb->entries());
  EXPECT_TRUE(f->has_tree());
  ASSERT_TRUE(f->EncodeAll(v, codes2).ok());
  EXPECT_EQ(codes, codes2);

  lf::model::Codebook q;
  cb->ToProto(&q, true, false, "blocks8");
  EXPECT_EQ(q.data().size(), 300u * 48);
  EXPECT_GT(q.quantization_max_error(), 0.0);
  auto g = VqCodebook::FromProto(q);
  ASSERT_TRUE(g.ok());
  EXPECT_FALSE(g->has_tree());
  double worst = 0;
  for (size_t i = 0; i < cb->entries().size(); ++i)
    worst = std::max(worst, std::fabs(double(g->entries()[i]) - cb->entries()[i]));
  EXPECT_LE(worst, q.quantization_max_error() + 1e-6);
  EXPECT_LE(q.quantization_max_error(), q.scale() * 0.5 + 1e-6);

  // Damaged protos are refused with Corruption.
  lf::model::Codebook bad = p;
  bad.mutable_data()->pop_back();
  EXPECT_EQ(VqCodebook::FromProto(bad).status().code(), Status::Code::kCorruption);
  bad = p;
  bad.set_count(70000);
  EXPECT_EQ(VqCodebook::FromProto(bad).status().ToString(),
            "Corruption: codebook 'blocks': count 70000 outside [1, 65536]");
  bad = p;
  bad.mutable_tree()->resize(bad.tree().size() / 2);
  EXPECT_EQ(VqCodebook::FromProto(bad).status().code(), Status::Code::kCorruption);
  bad = p;
  (*bad.mutable_tree())[4] = static_cast<char>(0);  // root's child 0 -> 0 (a cycle)
  (*bad.mutable_tree())[5] = (*bad.mutable_tree())[6] = (*bad.mutable_tree())[7] = 0;
  EXPECT_EQ(VqCodebook::FromProto(bad).status().code(), Status::Code::kCorruption);
}

}  // namespace
}  // namespace lf::codec
