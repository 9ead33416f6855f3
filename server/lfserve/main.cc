// lfserve: the light-field streaming daemon. See server.h and protocol/README.md.
#include <csignal>
#include <cstdio>
#include <exception>

#include "common/util/log.h"
#include "server/lfserve/config.h"
#include "server/lfserve/server.h"

int main(int argc, char** argv) {
  try {
    lf::serve::ServerConfig config;
    if (int rc = lf::serve::ParseCommandLine(argc, argv, &config); rc >= 0) return rc;
    lf::log::Level level;
    if (lf::log::ParseLevel(config.log_level, &level)) lf::log::SetLevel(level);
    std::signal(SIGPIPE, SIG_IGN);
    lf::serve::Server server(std::move(config));
    return server.Run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lfserve: error: %s\n", e.what());
    return 1;
  }
}
