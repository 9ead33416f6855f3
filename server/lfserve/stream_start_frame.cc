#include "server/lfserve/stream_start_frame.h"

#include "protocol/framing.h"

namespace lf::serve {
namespace {

size_t VarintSize(uint64_t v) {
  size_t n = 1;
  while (v >= 0x80) {
    v >>= 7;
    ++n;
  }
  return n;
}

void AppendVarint(uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}

}  // namespace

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
  size_t header_part = header.empty() ? 0 : 1 + VarintSize(header.size()) + header.size();
  size_t inner = a.size() + header_part + b.size();
  size_t envelope = 1 + VarintSize(inner) + inner;
  AppendVarint(envelope, head);
  head->push_back(static_cast<char>(kEnvelopeTag));
  AppendVarint(inner, head);
  *head += a;
  if (!header.empty()) {
    head->push_back(static_cast<char>(kHeaderTag));
    AppendVarint(header.size(), head);
  }
  *tail += b;
}

}  // namespace lf::serve
