#include "server/lfserve/config.h"

#include <cstdio>
#include <functional>
#include <map>

#include <toml++/toml.h>

#include "common/util/file.h"
#include "common/util/flags.h"
#include "common/util/log.h"

namespace lf::serve {
namespace {

using Setter = std::function<Status(const toml::node&, const std::string& key)>;

Setter StringKey(std::string* out) {
  return [out](const toml::node& n, const std::string& key) -> Status {
    if (!n.is_string()) return Status::InvalidArgument(key + ": expected a string");
    *out = *n.value<std::string>();
    return Status::Ok();
  };
}

Setter IntKey(int64_t* out) {
  return [out](const toml::node& n, const std::string& key) -> Status {
    if (!n.is_integer()) return Status::InvalidArgument(key + ": expected an integer");
    *out = *n.value<int64_t>();
    return Status::Ok();
  };
}

Status ApplyTable(const toml::table& t, const std::string& prefix, const std::map<std::string, Setter>& keys,
                  const std::map<std::string, std::map<std::string, Setter>>& tables) {
  for (const auto& [k, node] : t) {
    std::string key = prefix + std::string(k.str());
    if (auto it = keys.find(std::string(k.str())); it != keys.end()) {
      LF_RETURN_IF_ERROR(it->second(node, key));
      continue;
    }
    if (auto it = tables.find(std::string(k.str())); it != tables.end()) {
      if (!node.is_table()) return Status::InvalidArgument(key + ": expected a table");
      LF_RETURN_IF_ERROR(ApplyTable(*node.as_table(), key + ".", it->second, {}));
      continue;
    }
    return Status::InvalidArgument(key + ": unknown key");
  }
  return Status::Ok();
}

}  // namespace

Status ParseConfigToml(const std::string& text, const std::string& origin, ServerConfig* c) {
  // toml++ (the shared library Debian ships) reports syntax errors by exception;
  // they stop here.
  toml::table table;
  try {
    table = toml::parse(text, origin);
  } catch (const toml::parse_error& e) {
    return Status::InvalidArgument(origin + ":" + std::to_string(e.source().begin.line) + ": " +
                                   std::string(e.description()));
  }
  Limits& l = c->limits;
  std::map<std::string, Setter> root = {
      {"listen", StringKey(&c->listen)},
      {"models", StringKey(&c->models_dir)},
      {"metrics_listen", StringKey(&c->metrics_listen)},
      {"threads", IntKey(&c->threads)},
      {"log_level", StringKey(&c->log_level)},
      {"server_name", StringKey(&c->server_name)},
      {"access_token", StringKey(&c->access_token)},
      {"access_token_file", StringKey(&c->access_token_file)},
      {"debug_drop_after_chunks", IntKey(&c->debug_drop_after_chunks)},
  };
  std::map<std::string, std::map<std::string, Setter>> tables = {
      {"tls", {{"cert", StringKey(&c->tls_cert)}, {"key", StringKey(&c->tls_key)}}},
      {"limits",
       {{"max_clients", IntKey(&l.max_clients)},
        {"max_connections_per_address", IntKey(&l.max_connections_per_address)},
        {"max_frame_bytes", IntKey(&l.max_frame_bytes)},
        {"send_queue_bytes", IntKey(&l.send_queue_bytes)},
        {"control_queue_bytes", IntKey(&l.control_queue_bytes)},
        {"max_held_bitmap_bytes", IntKey(&l.max_held_bitmap_bytes)},
        {"handshake_timeout_ms", IntKey(&l.handshake_timeout_ms)},
        {"frame_timeout_ms", IntKey(&l.frame_timeout_ms)},
        {"idle_timeout_ms", IntKey(&l.idle_timeout_ms)},
        {"write_timeout_ms", IntKey(&l.write_timeout_ms)},
        {"shutdown_grace_ms", IntKey(&l.shutdown_grace_ms)},
        {"drain_ms", IntKey(&l.drain_ms)},
        {"socket_send_buffer_bytes", IntKey(&l.socket_send_buffer_bytes)},
        {"newcomer_yield_bytes", IntKey(&l.newcomer_yield_bytes)},
        {"newcomer_timeout_ms", IntKey(&l.newcomer_timeout_ms)},
        {"unsent_bytes_low_water", IntKey(&l.unsent_bytes_low_water)},
        {"view_update_interval_ms", IntKey(&l.view_update_interval_ms)},
        {"max_client_messages_per_second", IntKey(&l.max_client_messages_per_second)}}},
  };
  return ApplyTable(table, "", root, tables).WithContext(origin);
}

Status FinishConfig(ServerConfig* c) {
  if (c->models_dir.empty()) return Status::InvalidArgument("no models directory: give --models DIR or models = \"DIR\"");
  std::string host;
  uint16_t port;
  LF_RETURN_IF_ERROR(SplitHostPort(c->listen, &host, &port).WithContext("listen"));
  if (!c->metrics_listen.empty()) LF_RETURN_IF_ERROR(SplitHostPort(c->metrics_listen, &host, &port).WithContext("metrics_listen"));
  if (c->threads < 1 || c->threads > 256) return Status::InvalidArgument("threads must be in [1, 256]");
  log::Level level;
  if (!log::ParseLevel(c->log_level, &level)) {
    return Status::InvalidArgument("log_level '" + c->log_level + "' is not debug, info, warn, error or off");
  }
  if (c->tls_cert.empty() != c->tls_key.empty()) return Status::InvalidArgument("TLS needs both a certificate and a key");
  const Limits& l = c->limits;
  struct Range {
    const char* name;
    int64_t v, lo, hi;
  } ranges[] = {
      {"max_clients", l.max_clients, 1, 1000000},
      {"max_connections_per_address", l.max_connections_per_address, 1, 1000000},
      {"max_frame_bytes", l.max_frame_bytes, 256, 64 << 20},
      {"send_queue_bytes", l.send_queue_bytes, 1024, 1ll << 30},
      {"control_queue_bytes", l.control_queue_bytes, 4096, 1ll << 30},
      {"max_held_bitmap_bytes", l.max_held_bitmap_bytes, 1, 64 << 20},
      {"handshake_timeout_ms", l.handshake_timeout_ms, 1, 3600000},
      {"frame_timeout_ms", l.frame_timeout_ms, 1, 3600000},
      {"idle_timeout_ms", l.idle_timeout_ms, 1, 86400000},
      {"write_timeout_ms", l.write_timeout_ms, 1, 3600000},
      {"shutdown_grace_ms", l.shutdown_grace_ms, 0, 3600000},
      {"drain_ms", l.drain_ms, 0, 3600000},
      {"socket_send_buffer_bytes", l.socket_send_buffer_bytes, 0, 1ll << 30},
      {"newcomer_yield_bytes", l.newcomer_yield_bytes, 0, 1ll << 30},
      {"newcomer_timeout_ms", l.newcomer_timeout_ms, 1, 3600000},
      {"unsent_bytes_low_water", l.unsent_bytes_low_water, 1024, 1ll << 30},
      {"view_update_interval_ms", l.view_update_interval_ms, 0, 60000},
      {"max_client_messages_per_second", l.max_client_messages_per_second, 0, 100000000},
      {"debug_drop_after_chunks", c->debug_drop_after_chunks, 0, INT32_MAX},
  };
  for (const Range& r : ranges) {
    if (r.v < r.lo || r.v > r.hi) {
      return Status::InvalidArgument(std::string("limits.") + r.name + " = " + std::to_string(r.v) + " is outside [" +
                                     std::to_string(r.lo) + ", " + std::to_string(r.hi) + "]");
    }
  }
  if (!c->access_token_file.empty()) {
    LF_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(c->access_token_file));
    std::string t(bytes.begin(), bytes.end());
    while (!t.empty() && (t.back() == '\n' || t.back() == '\r' || t.back() == ' ')) t.pop_back();
    if (t.empty()) return Status::InvalidArgument(c->access_token_file + ": access token file is empty");
    c->access_token = t;
  }
  if (c->access_token.size() > 1024) return Status::InvalidArgument("access token is longer than 1024 bytes");
  return Status::Ok();
}

int ParseCommandLine(int argc, char** argv, ServerConfig* out) {
  ServerConfig f = *out;  // flag values; defaults shown in --help
  std::string config_path;
  Flags flags("lfserve",
              "Serves every .lfm model in a directory to lightfield clients: progressive, breadth-first\n"
              "streaming over TCP (optionally TLS), Prometheus metrics over HTTP. SIGHUP reloads the\n"
              "catalog, SIGTERM shuts down gracefully. Flags override the --config file.");
  flags.Add("--config", &config_path, "TOML configuration file (optional)");
  flags.Add("--listen", &f.listen, "address to serve on, HOST:PORT (port 0: any free port)");
  flags.Add("--models", &f.models_dir, "directory of .lfm model files");
  flags.Add("--metrics-listen", &f.metrics_listen, "HOST:PORT for the HTTP metrics endpoint (/metrics)");
  flags.Add("--threads", &f.threads, "I/O threads");
  flags.AddChoice("--log-level", &f.log_level, {"debug", "info", "warn", "error", "off"}, "log level");
  flags.Add("--server-name", &f.server_name, "name sent in the handshake");
  flags.Add("--access-token", &f.access_token, "require this token in every Hello");
  flags.Add("--access-token-file", &f.access_token_file, "read the required token from this file");
  flags.Add("--tls-cert", &f.tls_cert, "PEM certificate chain: serve TLS");
  flags.Add("--tls-key", &f.tls_key, "PEM private key for --tls-cert");
  Limits& l = f.limits;
  flags.Add("--max-clients", &l.max_clients, "sessions at once");
  flags.Add("--max-connections-per-address", &l.max_connections_per_address, "sessions per remote address");
  flags.Add("--max-frame-bytes", &l.max_frame_bytes, "largest frame a client may send");
  flags.Add("--send-queue-bytes", &l.send_queue_bytes,
            "chunk bytes a session commits ahead (queued here + unsent in the kernel): bounds what goes out in "
            "the old order after a ViewUpdate or Cancel");
  flags.Add("--unsent-bytes-low-water", &l.unsent_bytes_low_water,
            "TCP_NOTSENT_LOWAT per session: the next chunk waits until the kernel holds fewer unsent bytes");
  flags.Add("--view-update-interval-ms", &l.view_update_interval_ms,
            "a session applies at most one ViewUpdate per this many ms (later ones coalesce: the latest wins; 0: all)");
  flags.Add("--max-client-messages-per-second", &l.max_client_messages_per_second,
            "a session reads at most this many client messages per second, then pauses reading (0: no limit)");
  flags.Add("--control-queue-bytes", &l.control_queue_bytes, "replies queued per session before it is dropped");
  flags.Add("--max-held-bitmap-bytes", &l.max_held_bitmap_bytes, "largest resume bitmap");
  flags.Add("--handshake-timeout-ms", &l.handshake_timeout_ms, "connect to Hello");
  flags.Add("--frame-timeout-ms", &l.frame_timeout_ms, "first to last byte of a client frame");
  flags.Add("--idle-timeout-ms", &l.idle_timeout_ms, "no stream and no message");
  flags.Add("--write-timeout-ms", &l.write_timeout_ms, "a write making no progress");
  flags.Add("--shutdown-grace-ms", &l.shutdown_grace_ms, "SIGTERM: time for sessions to flush");
  flags.Add("--drain-ms", &l.drain_ms,
            "SIGTERM: first drain this long (GET /ready on the metrics listener answers 503, so a balancer "
            "takes the server out; serving goes on), then shut down (0: at once)");
  flags.Add("--socket-send-buffer-bytes", &l.socket_send_buffer_bytes, "SO_SNDBUF per session (0: OS default)");
  flags.Add("--newcomer-yield-bytes", &l.newcomer_yield_bytes,
            "while a session has not sent its level 0, the others write at most this many bytes at a time "
            "and yield between writes (0: off)");
  flags.Add("--newcomer-timeout-ms", &l.newcomer_timeout_ms,
            "a session stops counting as a newcomer this long after its Subscribe");
  flags.Add("--debug-drop-after-chunks", &f.debug_drop_after_chunks,
            "testing: drop each connection after it sent N chunks (0: off)");
  if (int rc = flags.ParseOrExit(argc, argv); rc >= 0) return rc;

  ServerConfig c = *out;
  if (!config_path.empty()) {
    StatusOr<std::vector<uint8_t>> bytes = ReadFileBytes(config_path);
    if (!bytes.ok()) {
      std::fprintf(stderr, "lfserve: %s\n", bytes.status().ToString().c_str());
      return 2;
    }
    Status s = ParseConfigToml(std::string(bytes->begin(), bytes->end()), config_path, &c);
    if (!s.ok()) {
      std::fprintf(stderr, "lfserve: %s\n", s.ToString().c_str());
      return 2;
    }
  }
#define LF_OVERRIDE(flag, member) \
  if (flags.WasSet(flag)) c.member = f.member
  LF_OVERRIDE("--listen", listen);
  LF_OVERRIDE("--models", models_dir);
  LF_OVERRIDE("--metrics-listen", metrics_listen);
  LF_OVERRIDE("--threads", threads);
  LF_OVERRIDE("--log-level", log_level);
  LF_OVERRIDE("--server-name", server_name);
  LF_OVERRIDE("--access-token", access_token);
  LF_OVERRIDE("--access-token-file", access_token_file);
  LF_OVERRIDE("--tls-cert", tls_cert);
  LF_OVERRIDE("--tls-key", tls_key);
  LF_OVERRIDE("--max-clients", limits.max_clients);
  LF_OVERRIDE("--max-connections-per-address", limits.max_connections_per_address);
  LF_OVERRIDE("--max-frame-bytes", limits.max_frame_bytes);
  LF_OVERRIDE("--send-queue-bytes", limits.send_queue_bytes);
  LF_OVERRIDE("--control-queue-bytes", limits.control_queue_bytes);
  LF_OVERRIDE("--max-held-bitmap-bytes", limits.max_held_bitmap_bytes);
  LF_OVERRIDE("--handshake-timeout-ms", limits.handshake_timeout_ms);
  LF_OVERRIDE("--frame-timeout-ms", limits.frame_timeout_ms);
  LF_OVERRIDE("--idle-timeout-ms", limits.idle_timeout_ms);
  LF_OVERRIDE("--write-timeout-ms", limits.write_timeout_ms);
  LF_OVERRIDE("--shutdown-grace-ms", limits.shutdown_grace_ms);
  LF_OVERRIDE("--drain-ms", limits.drain_ms);
  LF_OVERRIDE("--socket-send-buffer-bytes", limits.socket_send_buffer_bytes);
  LF_OVERRIDE("--newcomer-yield-bytes", limits.newcomer_yield_bytes);
  LF_OVERRIDE("--newcomer-timeout-ms", limits.newcomer_timeout_ms);
  LF_OVERRIDE("--unsent-bytes-low-water", limits.unsent_bytes_low_water);
  LF_OVERRIDE("--view-update-interval-ms", limits.view_update_interval_ms);
  LF_OVERRIDE("--max-client-messages-per-second", limits.max_client_messages_per_second);
  LF_OVERRIDE("--debug-drop-after-chunks", debug_drop_after_chunks);
#undef LF_OVERRIDE
  Status s = FinishConfig(&c);
  if (!s.ok()) {
    std::fprintf(stderr, "lfserve: %s\n", s.ToString().c_str());
    return 2;
  }
  *out = c;
  return -1;
}

}  // namespace lf::serve
