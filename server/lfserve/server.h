// lfserve's top level: loads the catalog, listens (plain TCP or TLS), accepts
// into one strand per session, runs the io_context on a pool of threads, and
// handles signals: SIGHUP reloads the catalog (live sessions keep their
// models), SIGTERM/SIGINT first drain for limits.drain_ms (GET /ready answers
// 503, serving goes on), then stop accepting, tell every session (finishing
// the frames in flight) and exit once they are gone or the grace time is over.
#pragma once

#include <memory>

#include "server/lfserve/config.h"

namespace lf::serve {

class Server {
 public:
  explicit Server(ServerConfig config);
  ~Server();
  // Runs until shut down; returns the process exit code. Prints
  // "listening on HOST:PORT" (flushed) once the socket accepts connections.
  int Run();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace lf::serve
