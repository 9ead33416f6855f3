// Fuzz target: server/lfserve/config.h ParseConfigToml + FinishConfig (the
// server's TOML configuration file) and SplitHostPort on the addresses.
// Input: the TOML text. access_token_file is cleared before FinishConfig (the
// fuzzer must not read files named by its input).
// Invariants of an accepted config: every limit positive where FinishConfig
// requires it; the listen address splits.
#include <string>

#include "server/lfserve/config.h"
#include "tests/fuzz/fuzz_seeds.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  std::string text(reinterpret_cast<const char*>(data), size);
  lf::serve::ServerConfig c;
  c.models_dir = "/nonexistent";
  lf::Status s = lf::serve::ParseConfigToml(text, "fuzz.toml", &c);
  if (!s.ok()) {
    LF_FUZZ_CHECK(s.message().find("fuzz.toml") != std::string::npos);
    return 0;
  }
  c.access_token_file.clear();
  std::string host;
  uint16_t port = 0;
  (void)lf::serve::SplitHostPort(c.listen, &host, &port);
  if (!c.metrics_listen.empty()) (void)lf::serve::SplitHostPort(c.metrics_listen, &host, &port);
  if (lf::serve::FinishConfig(&c).ok()) {
    LF_FUZZ_CHECK(lf::serve::SplitHostPort(c.listen, &host, &port).ok());
    LF_FUZZ_CHECK(c.threads >= 1);
    LF_FUZZ_CHECK(c.limits.max_frame_bytes > 0 && c.limits.max_clients > 0);
  }
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  return {
      ToBytes("listen = \"127.0.0.1:7878\"\nmodels = \"/srv/models\"\nmetrics_listen = \"[::1]:9464\"\n"
              "threads = 2\nlog_level = \"info\"\nserver_name = \"lfserve\"\naccess_token = \"secret\"\n"
              "[tls]\ncert = \"server.pem\"\nkey = \"server.key\"\n"
              "[limits]\nmax_clients = 10\nmax_connections_per_address = 2\nmax_frame_bytes = 65536\n"
              "send_queue_bytes = 262144\ncontrol_queue_bytes = 1048576\nmax_held_bitmap_bytes = 65536\n"
              "handshake_timeout_ms = 5000\nframe_timeout_ms = 10000\nidle_timeout_ms = 120000\n"
              "write_timeout_ms = 30000\nshutdown_grace_ms = 5000\nsocket_send_buffer_bytes = 0\n"),
      ToBytes("listen = \"0.0.0.0:0\"\n"),
      ToBytes("threads = 9223372036854775807\n[limits]\nmax_frame_bytes = -1\n"),
      ToBytes("unknown = 1\n"),
      ToBytes("listen = 7\n"),
  };
}
