// The wait before a reconnect, shared by the streaming client (client/lib)
// and lfload's sessions: the base wait (--reconnect-backoff-ms), doubled per
// connection in a row that ended without bringing new chunks, at most 2 s.
// Header-only so that lfload, which has its own Asio transport, needs no link
// to lf_client.
#pragma once

#include <algorithm>

namespace lf::client {

inline constexpr int kMaxReconnectBackoffMs = 2000;

// `unproductive`: connections in a row before this wait that ended without
// new chunks (0 after a connection that brought some, or on the first drop).
constexpr int ReconnectBackoffMs(int base_ms, int unproductive) {
  return std::min(kMaxReconnectBackoffMs, base_ms << std::clamp(unproductive, 0, 6));
}

}  // namespace lf::client
