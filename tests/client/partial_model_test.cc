// PartialModel against chunks as they come off the wire: good ones, corrupted,
// truncated, misplaced and duplicated ones (each with its exact error).
#include "client/lib/partial_model.h"

#include <gtest/gtest.h>

#include "common/util/checksum.h"
#include "common/util/file.h"
#include "tests/server/test_support.h"

namespace lf::client {
namespace {

class PartialModelTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::MakeTempDir("lf-partial-");
    model_ = testing::WriteTwoSphereModel(dir_, "pm", {2, 3}, 3000);
    auto r = codec::ModelReader::FromBytes(model_.bytes, "pm");
    ASSERT_TRUE(r.ok());
    reader_.emplace(std::move(*r));
    start_.set_stream_id(1);
    start_.set_model("pm");
    start_.set_kind(proto::MODEL_KIND_TWO_SPHERE);
    start_.set_fingerprint(42);
    auto h = reader_->header_message();
    start_.set_header(h.data(), h.size());
    start_.set_chunk_count(5);
    start_.add_chunks_per_level(2);
    start_.add_chunks_per_level(3);
    start_.set_max_level(1);
  }
  proto::Chunk WireChunk(uint32_t i) { return testing::WireChunk(*reader_, i); }
  std::string dir_;
  testing::SyntheticModel model_;
  std::optional<codec::ModelReader> reader_;
  proto::StreamStart start_;
};

TEST_F(PartialModelTest, AssemblesTheExactFile) {
  auto pm = PartialModel::Create(start_);
  ASSERT_TRUE(pm.ok()) << pm.status().ToString();
  EXPECT_EQ((*pm)->complete_levels(), 0u);
  for (uint32_t i : {3u, 0u, 4u, 1u}) ASSERT_TRUE((*pm)->Insert(WireChunk(i)).ok());
  EXPECT_EQ((*pm)->complete_levels(), 1u);
  EXPECT_TRUE((*pm)->level_complete(0));
  EXPECT_FALSE((*pm)->level_complete(1));
  EXPECT_EQ((*pm)->held_in_level(1), 2u);
  EXPECT_EQ((*pm)->HeldBitmap(), std::string(1, static_cast<char>(0b11011)));
  EXPECT_EQ((*pm)->AssembleFile().status().ToString(), "InvalidArgument: model 'pm' is incomplete: 4 of 5 chunks");
  ASSERT_TRUE((*pm)->Insert(WireChunk(2)).ok());
  EXPECT_EQ((*pm)->complete_levels(), 2u);
  auto file = (*pm)->AssembleFile();
  ASSERT_TRUE(file.ok());
  EXPECT_TRUE(*file == model_.bytes);
  auto raw = (*pm)->chunk(2)->raw();
  EXPECT_TRUE(std::vector<uint8_t>(raw.begin(), raw.end()) == *reader_->ReadChunk(2));
  auto raw1 = (*pm)->chunk(1)->raw();
  EXPECT_TRUE(std::vector<uint8_t>(raw1.begin(), raw1.end()) == *reader_->ReadChunk(1));
}

TEST_F(PartialModelTest, RejectsBadChunks) {
  auto pm = *PartialModel::Create(start_);
  proto::Chunk c = WireChunk(1);
  // Corrupted byte.
  proto::Chunk bad = c;
  (*bad.mutable_data())[10] ^= 1;
  uint32_t crc = Crc32c(reinterpret_cast<const uint8_t*>(bad.data().data()), bad.data().size());
  char hex[2][16];
  std::snprintf(hex[0], 16, "0x%08x", c.crc32c());
  std::snprintf(hex[1], 16, "0x%08x", crc);
  EXPECT_EQ(pm->Insert(bad).ToString(),
            std::string("Corruption: chunk 1: checksum mismatch (stored ") + hex[0] + ", computed " + hex[1] + ")");
  // The same for an uncompressed chunk (checked without the codec's copy).
  proto::Chunk plain = WireChunk(0);
  ASSERT_EQ(plain.compression(), 0u);
  (*plain.mutable_data())[0] ^= 1;
  uint32_t crc0 = Crc32c(reinterpret_cast<const uint8_t*>(plain.data().data()), plain.data().size());
  char hex0[2][16];
  std::snprintf(hex0[0], 16, "0x%08x", WireChunk(0).crc32c());
  std::snprintf(hex0[1], 16, "0x%08x", crc0);
  EXPECT_EQ(pm->Insert(plain).ToString(),
            std::string("Corruption: chunk 0: checksum mismatch (stored ") + hex0[0] + ", computed " + hex0[1] + ")");
  proto::Chunk liar = WireChunk(0);
  liar.set_raw_size(liar.raw_size() + 1);
  EXPECT_EQ(pm->Insert(liar).ToString(), "Corruption: chunk 0: uncompressed chunk with raw size " +
                                             std::to_string(liar.raw_size()) + " != stored size " +
                                             std::to_string(liar.data().size()));
  // Truncated data: the CRC no longer matches.
  proto::Chunk cut = c;
  cut.mutable_data()->resize(c.data().size() - 1);
  EXPECT_EQ(pm->Insert(cut).code(), Status::Code::kCorruption);
  // Misplaced.
  proto::Chunk lvl = c;
  lvl.set_level(1);
  EXPECT_EQ(pm->Insert(lvl).ToString(), "Corruption: chunk 1 says level 1 but its index is in level 0");
  proto::Chunk far = c;
  far.set_index(5);
  EXPECT_EQ(pm->Insert(far).ToString(), "Corruption: chunk 5 is beyond the model's 5 chunks");
  // Raw size lies about the content (uncompressed chunk).
  EXPECT_EQ(pm->held_chunks(), 0u);
  ASSERT_TRUE(pm->Insert(c).ok());
  EXPECT_EQ(pm->Insert(c).ToString(), "InvalidArgument: chunk 1 received twice");
  EXPECT_EQ(pm->held_chunks(), 1u);
}

TEST_F(PartialModelTest, RejectsBadStreamStart) {
  proto::StreamStart s = start_;
  s.set_kind(static_cast<proto::ModelKind>(9));
  EXPECT_EQ(PartialModel::Create(s).status().ToString(), "Corruption: stream_start: unknown model kind 9");
  s = start_;
  s.set_kind(proto::MODEL_KIND_SPHERE_PLANE);
  EXPECT_EQ(PartialModel::Create(s).status().ToString(),
            "Corruption: stream_start: the model header's kind differs from the stream's");
  s = start_;
  s.set_header("\xff\xff");
  EXPECT_EQ(PartialModel::Create(s).status().ToString(), "Corruption: stream_start: the model header does not parse");
  s = start_;
  s.set_chunk_count(6);
  EXPECT_EQ(PartialModel::Create(s).status().ToString(),
            "Corruption: stream_start: chunks_per_level does not add up to chunk_count");
}

}  // namespace
}  // namespace lf::client
