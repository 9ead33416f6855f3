// lfserve's configuration: defaults, an optional TOML file, then command-line
// flags (a flag that is given wins over the file). Every limit has a safe
// default, so `lfserve --listen 127.0.0.1:0 --models DIR` needs no file.
//
// TOML layout (every key optional; unknown keys are errors):
//   listen = "127.0.0.1:7878"        models = "/srv/models"
//   metrics_listen = "127.0.0.1:9464" threads = 2   log_level = "info"
//   server_name = "lfserve"           access_token = "..."  access_token_file = "..."
//   [tls]    cert = "server.pem"  key = "server.key"
//   [limits] max_clients, max_connections_per_address, max_frame_bytes,
//            send_queue_bytes, control_queue_bytes, max_held_bitmap_bytes,
//            handshake_timeout_ms, frame_timeout_ms, idle_timeout_ms,
//            write_timeout_ms, shutdown_grace_ms, drain_ms, socket_send_buffer_bytes,
//            newcomer_yield_bytes, newcomer_timeout_ms, unsent_bytes_low_water,
//            view_update_interval_ms, max_client_messages_per_second
#pragma once

#include <algorithm>
#include <cstdint>
#include <string>

#include "common/util/host_port.h"
#include "common/util/status.h"

namespace lf::serve {

struct Limits {
  int64_t max_clients = 1024;                 // sessions at once; more are refused with ERROR_LIMIT
  int64_t max_connections_per_address = 64;   // per remote IP address
  int64_t max_frame_bytes = 65536;            // largest frame a client may send
  // Chunk bytes one session commits in the old order: the next chunk is taken
  // from the scheduler only while the bytes queued in the session plus those
  // the kernel has not sent yet (SIOCOUTQNSD), plus that chunk, stay within
  // this (a chunk is always taken when nothing is queued and the kernel holds
  // less than unsent_bytes_low_water). So after a ViewUpdate takes effect or
  // a Cancel arrives, at most max(send_queue_bytes, unsent_bytes_low_water +
  // one chunk frame) of chunk frames go out in the old order.
  int64_t send_queue_bytes = 64 * 1024;
  // TCP_NOTSENT_LOWAT of every session socket: the writer waits for fewer than
  // this many unsent bytes in the kernel before it takes the next chunk. Used
  // as min(this, send_queue_bytes).
  int64_t unsent_bytes_low_water = 16 * 1024;
  // ViewUpdates are coalesced: only the latest view is kept, and it takes
  // effect at once if no view took effect on the session in this many ms,
  // otherwise when that much time has passed since the last one. 0: every
  // update takes effect at once.
  int64_t view_update_interval_ms = 20;
  // A session reads at most this many client messages per second (in windows
  // of 50 ms); beyond that it stops reading until the window ends, so TCP
  // pushes back on a client that floods (a viewer needs ~100/s). 0: no limit.
  int64_t max_client_messages_per_second = 2000;
  int64_t control_queue_bytes = 1 << 20;      // replies queued for a client that does not read
  int64_t max_held_bitmap_bytes = 65536;      // Subscribe.held_chunks
  int64_t handshake_timeout_ms = 5000;        // connect (and TLS) to Hello
  int64_t frame_timeout_ms = 10000;           // first to last byte of one client frame
  int64_t idle_timeout_ms = 120000;           // no stream and nothing received
  int64_t write_timeout_ms = 30000;           // one write making no progress
  int64_t shutdown_grace_ms = 5000;           // SIGTERM: time for sessions to flush
  // SIGTERM: first this long "draining" (GET /ready answers 503 so a balancer
  // takes the server out; accepting and streaming go on), then the shutdown
  // above. 0: shut down at once.
  int64_t drain_ms = 0;
  int64_t socket_send_buffer_bytes = 0;       // SO_SNDBUF per session; 0: the OS default
  // Newcomers first: while any session's stream has not finished sending level
  // 0 (a "newcomer"), every other session writes at most this many bytes at a
  // time and yields the event loop between writes. 0: off (fair per session).
  int64_t newcomer_yield_bytes = 16 * 1024;
  // A session stops counting as a newcomer this long after its Subscribe even
  // if its level 0 is not out yet (a client that does not read must not slow
  // every other session for long). Checked on the session watchdog's tick
  // (a quarter of the shortest other timeout, 20 ms to 1 s).
  int64_t newcomer_timeout_ms = 2000;
};

struct ServerConfig {
  std::string listen = "127.0.0.1:7878";
  std::string models_dir;
  std::string metrics_listen;  // empty: no metrics endpoint
  int64_t threads = 2;
  std::string log_level = "info";
  std::string server_name = "lfserve";
  std::string access_token;       // empty: no token required
  std::string access_token_file;  // read at start; overrides access_token
  std::string tls_cert, tls_key;  // both set: TLS
  Limits limits;
  // Testing aid: drop every connection after it has sent this many chunks (0: off).
  int64_t debug_drop_after_chunks = 0;

  bool tls() const { return !tls_cert.empty(); }
  int64_t unsent_low_water() const { return std::min(limits.unsent_bytes_low_water, limits.send_queue_bytes); }
};

// Parses TOML text into `config` (keys absent from the text keep their values).
// Errors name the file (`origin`), the key and, for syntax errors, the line.
Status ParseConfigToml(const std::string& text, const std::string& origin, ServerConfig* config);

// Checks ranges and combinations; reads access_token_file.
Status FinishConfig(ServerConfig* config);

// The whole command line: flags, --config FILE, --help. Returns -1 to go on,
// otherwise the exit code (0 after --help, 2 on a bad flag or file).
int ParseCommandLine(int argc, char** argv, ServerConfig* config);

// "host:port" or "[v6]:port"; port 0 allowed (common/util/host_port.h).
using ::lf::SplitHostPort;

}  // namespace lf::serve
