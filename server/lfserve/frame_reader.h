// Reads client frames from a Transport and parses them into validated
// messages (protocol/framing.h, protocol/validate.h). Remembers when the
// current partial frame began, for the session's frame timeout.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <optional>

#include <boost/asio/awaitable.hpp>

#include "common/util/status.h"
#include "protocol/framing.h"
#include "protocol/validate.h"
#include "server/lfserve/transport.h"

namespace lf::serve {

class FrameReader {
 public:
  using Clock = std::chrono::steady_clock;

  struct Result {
    enum class Kind { kMessage, kClosed, kBadFrame, kBadMessage, kIOError };
    Kind kind;
    proto::ClientMessage message;  // kMessage
    Status status;                 // why, for every other kind (kClosed: OK or truncation)
  };

  FrameReader(size_t max_frame_bytes, const proto::ClientLimits& limits) : decoder_(max_frame_bytes, 1024), limits_(limits) {}

  // The next message, or why there is none. `bytes_read` is increased by what
  // was read. `before_wait` (if set) is called when no complete frame is
  // buffered, just before reading from the transport.
  boost::asio::awaitable<Result> Read(Transport& t, uint64_t* bytes_read,
                                      const std::function<void()>& before_wait = {});
  // Reads and discards until the peer closes (after a fatal error).
  boost::asio::awaitable<void> Drain(Transport& t);

  // Set while an incomplete frame is buffered.
  std::optional<Clock::time_point> partial_since() const { return partial_since_; }
  size_t buffer_capacity() const { return decoder_.capacity(); }

 private:
  proto::FrameDecoder decoder_;
  const proto::ClientLimits& limits_;
  std::optional<Clock::time_point> partial_since_;
};

}  // namespace lf::serve
