#include "server/lfserve/stream_start_frame.h"

#include "protocol/framing.h"
#include "protocol/lfproto.pb.h"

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

void AppendHeaderRestFrame(uint32_t stream_id, size_t rest_size, std::string* head) {
  constexpr uint8_t kEnvelopeTag = (proto::ServerMessage::kHeaderRestFieldNumber << 3) | 2;
  constexpr uint8_t kIdTag = (proto::HeaderRest::kStreamIdFieldNumber << 3) | 0;
  constexpr uint8_t kDataTag = (proto::HeaderRest::kDataFieldNumber << 3) | 2;
  static_assert(proto::ServerMessage::kHeaderRestFieldNumber < 16, "one-byte tags");
  const auto rs = static_cast<uint32_t>(rest_size);  // <= the container's 64 MiB header cap
  size_t inner = (stream_id ? 1 + proto::Varint32Size(stream_id) : 0) +
                 (rest_size ? 1 + proto::Varint32Size(rs) + rest_size : 0);
  size_t envelope = 1 + proto::Varint32Size(static_cast<uint32_t>(inner)) + inner;
  proto::AppendVarint32(static_cast<uint32_t>(envelope), head);
  head->push_back(static_cast<char>(kEnvelopeTag));
  proto::AppendVarint32(static_cast<uint32_t>(inner), head);
  if (stream_id) {
    head->push_back(static_cast<char>(kIdTag));
    proto::AppendVarint32(stream_id, head);
  }
  if (rest_size) {
    head->push_back(static_cast<char>(kDataTag));
    proto::AppendVarint32(rs, head);
  }
}

size_t DeferredHeaderOffset(uint32_t kind, std::span<const uint8_t> header) {
  constexpr uint64_t kCodebooksField = 10;  // lf.model.ModelHeader.codebooks
  if (kind != static_cast<uint32_t>(proto::MODEL_KIND_TWO_SPHERE)) return header.size();
  const uint8_t* p = header.data();
  const uint8_t* end = p + header.size();
  auto varint = [&](uint64_t* v) {
    *v = 0;
    for (int shift = 0; shift < 64 && p < end; shift += 7) {
      uint8_t b = *p++;
      *v |= static_cast<uint64_t>(b & 0x7f) << shift;
      if (!(b & 0x80)) return true;
    }
    return false;
  };
  size_t first = header.size();  // the first codebooks record
  while (p < end) {
    const size_t at = static_cast<size_t>(p - header.data());
    uint64_t tag = 0, n = 0;
    if (!varint(&tag)) return header.size();
    switch (tag & 7) {
      case 0:
        if (!varint(&n)) return header.size();
        break;
      case 1:
        if (end - p < 8) return header.size();
        p += 8;
        break;
      case 2:
        if (!varint(&n) || n > static_cast<uint64_t>(end - p)) return header.size();
        p += n;
        break;
      case 5:
        if (end - p < 4) return header.size();
        p += 4;
        break;
      default:
        return header.size();
    }
    if ((tag >> 3) == kCodebooksField) {
      if (first == header.size()) first = at;
    } else if (first != header.size()) {
      return header.size();  // another field after the codebooks: not a suffix
    }
  }
  return first;
}

}  // namespace lf::serve
