#include "protocol/validate.h"

#include <algorithm>
#include <cmath>

namespace lf::proto {
namespace {

Status TooLong(const char* field, size_t n, size_t limit) {
  return Status::InvalidArgument(std::string(field) + " is " + std::to_string(n) + " bytes, over the limit of " +
                                 std::to_string(limit));
}

bool Finite(const Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

}  // namespace

const char* MessageName(const ClientMessage& m) {
  switch (m.msg_case()) {
    case ClientMessage::kHello: return "hello";
    case ClientMessage::kCatalogRequest: return "catalog_request";
    case ClientMessage::kSubscribe: return "subscribe";
    case ClientMessage::kViewUpdate: return "view_update";
    case ClientMessage::kCancel: return "cancel";
    case ClientMessage::kPing: return "ping";
    case ClientMessage::MSG_NOT_SET: return "empty";
  }
  return "unknown";
}

ServerMessage MakeError(ErrorCode code, const std::string& message, bool fatal, uint32_t stream_id) {
  ServerMessage m;
  Error* e = m.mutable_error();
  e->set_code(code);
  e->set_message(message);
  e->set_fatal(fatal);
  if (stream_id != 0) e->set_stream_id(stream_id);
  return m;
}

const char* MessageName(const ServerMessage& m) {
  switch (m.msg_case()) {
    case ServerMessage::kWelcome: return "welcome";
    case ServerMessage::kCatalog: return "catalog";
    case ServerMessage::kStreamStart: return "stream_start";
    case ServerMessage::kHeaderRest: return "header_rest";
    case ServerMessage::kChunk: return "chunk";
    case ServerMessage::kLevelComplete: return "level_complete";
    case ServerMessage::kStreamComplete: return "stream_complete";
    case ServerMessage::kError: return "error";
    case ServerMessage::kPong: return "pong";
    case ServerMessage::MSG_NOT_SET: return "empty";
  }
  return "unknown";
}

Status ValidateView(const View& v, const ClientLimits& limits) {
  if (!Finite(v.eye()) || !Finite(v.direction()) || !Finite(v.up()) || !std::isfinite(v.fov_y_deg()) || !std::isfinite(v.aspect())) {
    return Status::InvalidArgument("view has a NaN or infinite value");
  }
  const Vec3& e = v.eye();
  if (std::sqrt(e.x() * e.x() + e.y() * e.y() + e.z() * e.z()) > limits.max_eye_distance) {
    return Status::InvalidArgument("view eye is farther than " + std::to_string(limits.max_eye_distance) +
                                   " from the centre");
  }
  const Vec3& d = v.direction();
  if (d.x() == 0 && d.y() == 0 && d.z() == 0) return Status::InvalidArgument("view direction is zero");
  if (!(v.fov_y_deg() > 0 && v.fov_y_deg() < 180)) {
    return Status::InvalidArgument("view fov_y_deg must be in (0, 180)");
  }
  if (v.aspect() < 0 || v.aspect() > 100) return Status::InvalidArgument("view aspect must be in [0, 100]");
  return Status::Ok();
}

Status ValidateClientMessage(const ClientMessage& m, const ClientLimits& limits) {
  switch (m.msg_case()) {
    case ClientMessage::kHello:
      if (m.hello().client_name().size() > limits.max_name_bytes) {
        return TooLong("hello.client_name", m.hello().client_name().size(), limits.max_name_bytes);
      }
      if (m.hello().access_token().size() > limits.max_token_bytes) {
        return TooLong("hello.access_token", m.hello().access_token().size(), limits.max_token_bytes);
      }
      return Status::Ok();
    case ClientMessage::kSubscribe: {
      const Subscribe& s = m.subscribe();
      if (s.model().empty()) return Status::InvalidArgument("subscribe.model is empty");
      if (s.model().size() > limits.max_name_bytes) {
        return TooLong("subscribe.model", s.model().size(), limits.max_name_bytes);
      }
      if (s.held_chunks().size() > limits.max_held_bitmap_bytes) {
        return TooLong("subscribe.held_chunks", s.held_chunks().size(), limits.max_held_bitmap_bytes);
      }
      if (s.has_view()) return ValidateView(s.view(), limits).WithContext("subscribe");
      return Status::Ok();
    }
    case ClientMessage::kViewUpdate:
      if (!m.view_update().has_view()) return Status::InvalidArgument("view_update has no view");
      return ValidateView(m.view_update().view(), limits).WithContext("view_update");
    case ClientMessage::kCatalogRequest:
    case ClientMessage::kCancel:
    case ClientMessage::kPing:
      return Status::Ok();
    case ClientMessage::MSG_NOT_SET:
      return Status::InvalidArgument("empty or unknown message");
  }
  return Status::InvalidArgument("empty or unknown message");
}

namespace {

// A frame's message, parsed and then validated against `limits`.
template <class Message, class Limits>
StatusOr<Message> ParseAndValidate(std::span<const uint8_t> frame, const Limits& limits,
                                   Status (*validate)(const Message&, const Limits&)) {
  Message m;
  if (!m.ParseFromArray(frame.data(), static_cast<int>(frame.size()))) {
    return Status::Corruption("frame of " + std::to_string(frame.size()) + " bytes is not a " +
                              Message::descriptor()->name());
  }
  LF_RETURN_IF_ERROR(validate(m, limits));
  return m;
}

}  // namespace

StatusOr<ClientMessage> ParseClientMessage(std::span<const uint8_t> frame, const ClientLimits& limits) {
  return ParseAndValidate<ClientMessage, ClientLimits>(frame, limits, ValidateClientMessage);
}

Status CheckChunkRawSize(uint64_t raw_size, uint64_t stored_size, uint32_t compression, const ServerLimits& limits) {
  if (compression == 0) {
    if (raw_size != stored_size) {
      return Status::InvalidArgument("chunk.raw_size " + std::to_string(raw_size) + " of an uncompressed chunk is not its " +
                                     std::to_string(stored_size) + " stored bytes");
    }
    return Status::Ok();
  }
  if (raw_size > limits.max_chunk_raw_bytes) {
    return Status::InvalidArgument("chunk.raw_size " + std::to_string(raw_size) + " is over the limit of " +
                                   std::to_string(limits.max_chunk_raw_bytes) + " bytes for a compressed chunk");
  }
  if (raw_size > limits.expansion_free_bytes && raw_size / std::max<uint64_t>(stored_size, 1) >= limits.max_chunk_expansion) {
    return Status::InvalidArgument("chunk.raw_size " + std::to_string(raw_size) + " is more than " +
                                   std::to_string(limits.max_chunk_expansion) + " times its " +
                                   std::to_string(stored_size) + " stored bytes");
  }
  return Status::Ok();
}

Status ValidateServerMessage(const ServerMessage& m, const ServerLimits& limits) {
  switch (m.msg_case()) {
    case ServerMessage::kWelcome:
      if (m.welcome().server_name().size() > limits.max_text_bytes) {
        return TooLong("welcome.server_name", m.welcome().server_name().size(), limits.max_text_bytes);
      }
      return Status::Ok();
    case ServerMessage::kCatalog: {
      const Catalog& c = m.catalog();
      if (static_cast<size_t>(c.models_size()) > limits.max_catalog_entries) {
        return Status::InvalidArgument("catalog has " + std::to_string(c.models_size()) + " models, over the limit of " +
                                       std::to_string(limits.max_catalog_entries));
      }
      for (const CatalogEntry& e : c.models()) {
        if (e.name().size() > limits.max_text_bytes) return TooLong("catalog.name", e.name().size(), limits.max_text_bytes);
        if (static_cast<size_t>(e.chunks_per_level_size()) > limits.max_levels) {
          return Status::InvalidArgument("catalog entry '" + e.name() + "' has too many levels");
        }
      }
      return Status::Ok();
    }
    case ServerMessage::kStreamStart: {
      const StreamStart& s = m.stream_start();
      if (s.header().size() > limits.max_header_bytes) {
        return TooLong("stream_start.header", s.header().size(), limits.max_header_bytes);
      }
      if (s.header_rest_bytes() > limits.max_header_bytes - s.header().size()) {
        return Status::InvalidArgument("stream_start.header_rest_bytes " + std::to_string(s.header_rest_bytes()) +
                                       " makes the header longer than the limit of " +
                                       std::to_string(limits.max_header_bytes) + " bytes");
      }
      if (s.chunk_count() > limits.max_chunk_count) {
        return Status::InvalidArgument("stream_start.chunk_count " + std::to_string(s.chunk_count()) +
                                       " is over the limit of " + std::to_string(limits.max_chunk_count));
      }
      if (s.chunks_per_level_size() == 0 || static_cast<size_t>(s.chunks_per_level_size()) > limits.max_levels) {
        return Status::InvalidArgument("stream_start.chunks_per_level has " + std::to_string(s.chunks_per_level_size()) +
                                       " levels, expected 1 to " + std::to_string(limits.max_levels));
      }
      uint64_t sum = 0;
      for (uint32_t n : s.chunks_per_level()) sum += n;
      if (sum != s.chunk_count()) {
        return Status::InvalidArgument("stream_start.chunks_per_level sums to " + std::to_string(sum) +
                                       ", not chunk_count " + std::to_string(s.chunk_count()));
      }
      if (s.max_level() >= static_cast<uint32_t>(s.chunks_per_level_size())) {
        return Status::InvalidArgument("stream_start.max_level " + std::to_string(s.max_level()) +
                                       " is beyond the model's levels");
      }
      if (s.chunks_to_send() > s.chunk_count()) {
        return Status::InvalidArgument("stream_start.chunks_to_send exceeds chunk_count");
      }
      return Status::Ok();
    }
    case ServerMessage::kChunk: {
      const Chunk& c = m.chunk();
      if (c.data().size() > limits.max_chunk_bytes) {
        return TooLong("chunk.data", c.data().size(), limits.max_chunk_bytes);
      }
      if (c.raw_size() > limits.max_chunk_bytes) {
        return Status::InvalidArgument("chunk.raw_size " + std::to_string(c.raw_size()) + " is over the limit of " +
                                       std::to_string(limits.max_chunk_bytes));
      }
      if (c.compression() > 1) {
        return Status::InvalidArgument("chunk.compression " + std::to_string(c.compression()) + " is unknown");
      }
      // A chunk whose data travels apart (Connection::Receive's split path,
      // lfload's peek) is checked with its data's size by the caller.
      if (!c.data().empty()) return CheckChunkRawSize(c.raw_size(), c.data().size(), c.compression(), limits);
      return Status::Ok();
    }
    case ServerMessage::kError:
      if (m.error().message().size() > limits.max_text_bytes) {
        return TooLong("error.message", m.error().message().size(), limits.max_text_bytes);
      }
      return Status::Ok();
    case ServerMessage::kHeaderRest:
      // Whether it is the size StreamStart announced is the stream's to check.
      if (m.header_rest().data().size() > limits.max_header_bytes) {
        return TooLong("header_rest.data", m.header_rest().data().size(), limits.max_header_bytes);
      }
      return Status::Ok();
    case ServerMessage::kLevelComplete:
    case ServerMessage::kStreamComplete:
    case ServerMessage::kPong:
      return Status::Ok();
    case ServerMessage::MSG_NOT_SET:
      return Status::InvalidArgument("empty or unknown message");
  }
  return Status::InvalidArgument("empty or unknown message");
}

StatusOr<ServerMessage> ParseServerMessage(std::span<const uint8_t> frame, const ServerLimits& limits) {
  return ParseAndValidate<ServerMessage, ServerLimits>(frame, limits, ValidateServerMessage);
}

}  // namespace lf::proto
