// lfserve: the light-field streaming daemon. See server.h and protocol/README.md.
#include <csignal>
#include <cstdio>
#include <exception>

#include "common/util/log.h"
#include "common/util/process.h"
#include "server/lfserve/config.h"
#include "server/lfserve/server.h"

int main(int argc, char** argv) {
  try {
    lf::serve::ServerConfig config;
    if (int rc = lf::serve::ParseCommandLine(argc, argv, &config); rc >= 0) return rc;
    lf::log::Level level;
    if (lf::log::ParseLevel(config.log_level, &level)) lf::log::SetLevel(level);
    std::signal(SIGPIPE, SIG_IGN);
    // One descriptor per session: without this a soft limit of 1,024 stops
    // accepting at about 1,020 sessions whatever --max-clients says.
    int fd_limit = lf::RaiseFdLimit();
    if (fd_limit > 0 && static_cast<int64_t>(fd_limit) < static_cast<int64_t>(config.limits.max_clients) + 64)
      lf::log::Warn("fd_limit_low", {{"rlimit_nofile", fd_limit}, {"max_clients", static_cast<int64_t>(config.limits.max_clients)}});
    lf::serve::Server server(std::move(config));
    return server.Run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lfserve: error: %s\n", e.what());
    return 1;
  }
}
