#include "server/lfserve/stream_start_frame.h"

#include "protocol/framing.h"

namespace lf::serve {
void AppendStreamStartFrame(const proto::StreamStart& start, std::span<const uint8_t> header, std::string* head,
                            std::string* tail) {
  constexpr uint8_t kEnvelopeTag = (proto::ServerMessage::kStreamStartFieldNumber << 3) | 2;
  constexpr uint8_t kHeaderTag = (proto::StreamStart::kHeaderFieldNumber << 3) | 2;
  static_assert(proto::ServerMessage::kStreamStartFieldNumber < 16 && proto::StreamStart::kHeaderFieldNumber < 16,
                "one-byte tags");
  proto::StreamStart before;  // fields 1-4
  before.set_stream_id(start.stream_id());
  before.set_model(start.model());
  before.set_kind(start.kind());
  before.set_fingerprint(start.fingerprint());
  proto::StreamStart after = start;  // fields 6-9
  after.clear_stream_id();
  after.clear_model();
  after.clear_kind();
  after.clear_fingerprint();
  after.clear_header();
  std::string a = before.SerializeAsString(), b = after.SerializeAsString();
  // Sizes fit 32 bits: the container caps a model header at kMaxHeaderSize (64 MiB).
  const auto hs = static_cast<uint32_t>(header.size());
  size_t header_part = header.empty() ? 0 : 1 + proto::Varint32Size(hs) + header.size();
  size_t inner = a.size() + header_part + b.size();
  size_t envelope = 1 + proto::Varint32Size(static_cast<uint32_t>(inner)) + inner;
  proto::AppendVarint32(static_cast<uint32_t>(envelope), head);
  head->push_back(static_cast<char>(kEnvelopeTag));
  proto::AppendVarint32(static_cast<uint32_t>(inner), head);
  *head += a;
  if (!header.empty()) {
    head->push_back(static_cast<char>(kHeaderTag));
    proto::AppendVarint32(hs, head);
  }
  *tail += b;
}

}  // namespace lf::serve
