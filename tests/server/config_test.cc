#include "server/lfserve/config.h"

#include <gtest/gtest.h>

namespace lf::serve {
namespace {

TEST(ConfigToml, ParsesEveryKey) {
  ServerConfig c;
  const char* text = R"(
listen = "0.0.0.0:9000"
models = "/srv/models"
metrics_listen = "127.0.0.1:9464"
threads = 4
log_level = "warn"
access_token = "t"
[tls]
cert = "c.pem"
key = "k.pem"
[limits]
max_clients = 10
max_connections_per_address = 2
handshake_timeout_ms = 1234
socket_send_buffer_bytes = 65536
newcomer_yield_bytes = 0
newcomer_timeout_ms = 750
send_queue_bytes = 131072
unsent_bytes_low_water = 8192
view_update_interval_ms = 0
drain_ms = 2500
)";
  ASSERT_TRUE(ParseConfigToml(text, "x.toml", &c).ok());
  EXPECT_EQ(c.limits.drain_ms, 2500);
  EXPECT_EQ(c.listen, "0.0.0.0:9000");
  EXPECT_EQ(c.models_dir, "/srv/models");
  EXPECT_EQ(c.threads, 4);
  EXPECT_EQ(c.tls_key, "k.pem");
  EXPECT_EQ(c.limits.max_clients, 10);
  EXPECT_EQ(c.limits.handshake_timeout_ms, 1234);
  EXPECT_EQ(c.limits.socket_send_buffer_bytes, 65536);
  EXPECT_EQ(c.limits.newcomer_yield_bytes, 0);
  EXPECT_EQ(c.limits.newcomer_timeout_ms, 750);
  EXPECT_EQ(c.limits.send_queue_bytes, 131072);
  EXPECT_EQ(c.limits.unsent_bytes_low_water, 8192);
  EXPECT_EQ(c.limits.view_update_interval_ms, 0);
  EXPECT_EQ(c.limits.idle_timeout_ms, 120000);  // untouched default
  EXPECT_TRUE(FinishConfig(&c).ok());
}

TEST(ConfigToml, Errors) {
  ServerConfig c;
  EXPECT_EQ(ParseConfigToml("lisen = \"x\"", "a.toml", &c).ToString(), "InvalidArgument: a.toml: lisen: unknown key");
  EXPECT_EQ(ParseConfigToml("threads = \"two\"", "a.toml", &c).ToString(),
            "InvalidArgument: a.toml: threads: expected an integer");
  EXPECT_EQ(ParseConfigToml("[limits]\nmax_client = 1", "a.toml", &c).ToString(),
            "InvalidArgument: a.toml: limits.max_client: unknown key");
  EXPECT_EQ(ParseConfigToml("limits = 3", "a.toml", &c).ToString(), "InvalidArgument: a.toml: limits: expected a table");
  Status s = ParseConfigToml("listen = \"a\"\nthreads = = 2\n", "b.toml", &c);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(s.message().rfind("b.toml:2: ", 0), 0u) << s.message();
  // Truncated file.
  EXPECT_EQ(ParseConfigToml("listen = \"127.0", "c.toml", &c).code(), Status::Code::kInvalidArgument);
}

TEST(ConfigFinish, Ranges) {
  ServerConfig c;
  EXPECT_EQ(FinishConfig(&c).ToString(), "InvalidArgument: no models directory: give --models DIR or models = \"DIR\"");
  c.models_dir = "/m";
  c.limits.max_frame_bytes = 10;
  EXPECT_EQ(FinishConfig(&c).ToString(), "InvalidArgument: limits.max_frame_bytes = 10 is outside [256, 67108864]");
  c.limits.max_frame_bytes = 65536;
  EXPECT_EQ(ServerConfig().limits.newcomer_yield_bytes, 16384);  // on by default
  c.limits.newcomer_yield_bytes = -1;
  EXPECT_EQ(FinishConfig(&c).ToString(), "InvalidArgument: limits.newcomer_yield_bytes = -1 is outside [0, 1073741824]");
  c.limits.newcomer_yield_bytes = 16384;
  c.limits.newcomer_timeout_ms = 0;
  EXPECT_EQ(FinishConfig(&c).ToString(), "InvalidArgument: limits.newcomer_timeout_ms = 0 is outside [1, 3600000]");
  c.limits.newcomer_timeout_ms = 2000;
  // The view-change bounds: 64 KiB committed, 16 KiB unsent in the kernel, 20 ms.
  EXPECT_EQ(ServerConfig().limits.send_queue_bytes, 65536);
  EXPECT_EQ(ServerConfig().limits.unsent_bytes_low_water, 16384);
  EXPECT_EQ(ServerConfig().limits.view_update_interval_ms, 20);
  c.limits.unsent_bytes_low_water = 100000;
  EXPECT_TRUE(FinishConfig(&c).ok());
  EXPECT_EQ(c.unsent_low_water(), 65536);  // never above the budget
  c.limits.unsent_bytes_low_water = 512;
  EXPECT_EQ(FinishConfig(&c).ToString(),
            "InvalidArgument: limits.unsent_bytes_low_water = 512 is outside [1024, 1073741824]");
  c.limits.unsent_bytes_low_water = 16384;
  c.limits.view_update_interval_ms = -1;
  EXPECT_EQ(FinishConfig(&c).ToString(), "InvalidArgument: limits.view_update_interval_ms = -1 is outside [0, 60000]");
  c.limits.view_update_interval_ms = 20;
  c.listen = "localhost";
  EXPECT_EQ(FinishConfig(&c).ToString(), "InvalidArgument: listen: address 'localhost' is not host:port");
  c.listen = "127.0.0.1:70000";
  EXPECT_EQ(FinishConfig(&c).ToString(), "InvalidArgument: listen: address '127.0.0.1:70000' has no valid port (0-65535)");
  c.listen = "[::1]:0";
  c.tls_cert = "x";
  EXPECT_EQ(FinishConfig(&c).ToString(), "InvalidArgument: TLS needs both a certificate and a key");
  c.tls_cert = "";
  EXPECT_TRUE(FinishConfig(&c).ok());
  std::string host;
  uint16_t port;
  ASSERT_TRUE(SplitHostPort("[::1]:7878", &host, &port).ok());
  EXPECT_EQ(host, "::1");
  EXPECT_EQ(port, 7878);
}

}  // namespace
}  // namespace lf::serve
