// Fuzz target: the client's side of a stream: ParseServerMessage on each frame,
// client/lib/partial_model.h PartialModel::Create from the StreamStart and
// Insert for every Chunk (CRC, decompression, arena), as StreamClient does.
// Input: {[u8 flags][frame blob]}...; flags bit 0: Insert with the data given
// apart (the zero-copy path). The server limits are the defaults except
// max_chunk_count (the client's configured limit; the fuzzer's memory).
// Invariants: held counts never exceed the StreamStart's; a held chunk reads
// back with its info; a complete model assembles into a file ModelReader
// accepts.
#include "client/lib/partial_model.h"
#include "common/codec/model_file.h"
#include "protocol/validate.h"
#include "tests/fuzz/fuzz_seeds.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  lf::fuzz::Input in(data, size);
  lf::proto::ServerLimits limits;
  limits.max_chunk_count = 1u << 16;
  limits.max_chunk_bytes = 1u << 20;
  std::shared_ptr<lf::client::PartialModel> model;
  for (int k = 0; !in.empty() && k < 256; ++k) {
    const uint8_t flags = in.U8();
    auto frame = in.Blob();
    auto m = lf::proto::ParseServerMessage(frame, limits);
    if (!m.ok()) continue;
    if (m->has_stream_start() && !model) {
      auto p = lf::client::PartialModel::Create(m->stream_start());
      if (p.ok()) model = *p;
    } else if (m->has_chunk() && model) {
      const auto& c = m->chunk();
      const uint32_t held = model->held_chunks();
      lf::Status s = (flags & 1) ? model->Insert(c, lf::fuzz::AsSpan(c.data())) : model->Insert(c);
      LF_FUZZ_CHECK(model->held_chunks() == held + (s.ok() ? 1 : 0));
      if (s.ok()) {
        auto got = model->chunk(c.index());
        LF_FUZZ_CHECK(got && got->info.index == c.index() && got->info.raw_size == c.raw_size());
        LF_FUZZ_CHECK(got->raw().size() == c.raw_size());
      }
    }
  }
  if (!model) return 0;
  LF_FUZZ_CHECK(model->held_chunks() <= model->chunk_count());
  LF_FUZZ_CHECK(model->complete_levels() <= model->levels());
  (void)model->HeldBitmap();
  if (model->held_chunks() == model->chunk_count()) {
    auto file = model->AssembleFile();
    if (file.ok()) {
      auto r = lf::codec::ModelReader::FromBytes(std::move(file).value(), "assembled.lfm");
      LF_FUZZ_CHECK(r.ok());
      LF_FUZZ_CHECK(r->VerifyAll().ok());
    }
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  for (const Bytes* f : {&TwoSphereFile(16), &SppFile(0), &SppFile(3)})
    for (uint8_t flags : {0, 1}) {
      Bytes b;
      for (const auto& m : StreamMessages(*f)) {
        PutU8(&b, flags);
        PutBlob(&b, m.SerializeAsString());
      }
      seeds.push_back(b);
    }
  return seeds;
}
