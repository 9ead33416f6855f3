// The load generator: many light client sessions in one process, each a TCP
// connection speaking the protocol directly (Hello, Subscribe, then read the
// stream) on Boost.Asio. Sessions are spread over `threads` io_contexts, one
// thread each, so a session's state is touched by one thread only.
//
// A run: clients start over the ramp-up (client i at i * ramp_up / clients),
// each streams one model of the mix; when `repeat` is set a session that
// completes reconnects and streams again; with `hold` it stays connected
// after completing. The run ends when every session is done, or at
// `duration_s`, when whatever is still open is closed and counted unfinished.
//
// Times are measured per stream from the moment its connect starts:
// connect, Hello + Subscribe written, Welcome, StreamStart, the first chunk, first level (every chunk of level 0 held), each later level, and
// complete (StreamComplete after every chunk announced in StreamStart).
//
// Reconnects: a connection that fails, is closed, falls silent for
// io_timeout_ms, or ends with a retryable server error (TIMEOUT,
// SHUTTING_DOWN, LIMIT, INTERNAL) before its stream completes is opened again
// (through a balancer: on whichever server answers) after a backoff, and the
// stream resumes with Subscribe.held_chunks + fingerprint, so nothing arrives
// twice (a chunk held already is an error) and nothing is missing. A
// connection that brings no new chunk counts as a failure; after
// reconnect_attempts consecutive failures the stream fails naming the last
// cause. With verify_dir, every chunk (and the header) is compared byte for
// byte with the model file DIR/NAME.lfm.
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "common/util/status.h"

namespace lf::load {

struct ModelWeight {
  std::string name;
  double weight = 1;
};

// "a,b" or "a:3,b:1". InvalidArgument naming the bad entry.
StatusOr<std::vector<ModelWeight>> ParseModelMix(const std::string& text);

struct LoadOptions {
  std::string host = "127.0.0.1";
  uint16_t port = 7878;
  bool allow_remote = false;        // a non-loopback address needs this
  std::vector<ModelWeight> models;
  int clients = 1;
  double duration_s = 60;
  double ramp_up_s = 0;
  bool repeat = false;
  bool hold = false;
  int threads = 2;
  int64_t max_level = -1;           // < 0: all levels
  bool decode = false;              // CRC + zstd per chunk (codec::DecodeChunk)
  double view_updates_hz = 0;       // 0: none
  int connect_timeout_ms = 5000;
  std::string access_token;
  uint64_t seed = 1;
  int reconnect_attempts = 10;      // consecutive failed connections per stream before giving up (0: never reconnect)
  int reconnect_backoff_ms = 50;    // doubles per failure, up to 2 s
  int io_timeout_ms = 30000;        // silence on an open stream that counts as a dropped connection
  std::string verify_dir;           // non-empty: compare every chunk with DIR/NAME.lfm
  int receive_buffer_bytes = 0;     // SO_RCVBUF per connection (0: the OS default, autotuned)
  uint32_t protocol_version = 2;    // the Hello's: 2 (header codebooks may follow level 0) or 1 (all in StreamStart)
};

enum class Outcome { kCompleted, kError, kUnfinished };

struct StreamRecord {
  int client = 0;
  int model = 0;             // index into LoadOptions::models
  double start_s = 0;        // since the run began
  double launch_lag_ms = -1;      // the session began this late after its planned start (lfload's own loop)
  double connect_ms = -1;
  double hello_sent_ms = -1;     // the Hello + Subscribe write done
  double welcome_ms = -1;
  double stream_start_ms = -1;   // StreamStart read
  double first_chunk_ms = -1;    // the first Chunk read
  double first_level_ms = -1;
  double complete_ms = -1;
  double end_ms = -1;            // when the session closed (complete, error or deadline)
  std::vector<double> level_ms;  // per level, -1 until complete
  uint64_t bytes = 0;            // bytes read from the socket
  uint64_t chunks = 0;
  uint64_t chunk_data_bytes = 0;  // stored (compressed) chunk bytes
  uint64_t raw_bytes = 0;         // decompressed (with decode)
  uint32_t chunks_expected = 0;   // StreamStart.chunks_to_send
  uint32_t view_updates = 0;
  uint64_t server_bytes_reported = 0;  // StreamComplete.bytes_sent
  uint32_t reconnects = 0;        // connections opened again after the first
  uint64_t verified_chunks = 0;   // chunks found identical to the model file (verify_dir)
  std::string reconnect_cause;    // why the first reconnect happened
  Outcome outcome = Outcome::kUnfinished;
  std::string error;
};

struct LoadResult {
  std::vector<StreamRecord> streams;
  double elapsed_s = 0;       // wall time of the whole run
  double active_s = 0;        // first connect to the last stream's completion or error
  double decode_seconds = 0;  // summed over threads
  int peak_open = 0;          // most connections open at once (per-thread sums)
};

struct CatalogModel {
  std::string name;
  std::string kind;
  uint32_t max_level = 0;
  uint32_t chunk_count = 0;
  uint64_t file_bytes = 0;
};
// One blocking connection before the run: connect, Hello, CatalogRequest.
// Unavailable (naming the address) when the server cannot be reached,
// NotFound naming the model and the catalog when a model of the mix is not
// served, the server's error text otherwise. Bounded in time: the connect
// by --connect-timeout-ms, the reply (Welcome and Catalog) by --duration
// (at least 1 s, at most 5 s), after
// which it is Unavailable saying what the server did send.
StatusOr<std::vector<CatalogModel>> Preflight(const LoadOptions& options);

// Resolves the host (refusing non-loopback addresses unless allow_remote) and runs.
StatusOr<LoadResult> RunLoad(const LoadOptions& options);

}  // namespace lf::load
