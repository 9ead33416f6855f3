// lfload: many concurrent client sessions against one lfserve, with a report
// of times to first level and to completion, throughput, errors and (given
// its metrics endpoint or pid) the server's CPU and memory.
//
//   lfload --connect 127.0.0.1:7878 --model bunny --clients 1000 --ramp-up 1
//          --duration 60 --metrics-url http://127.0.0.1:9464/metrics --json

#include <cstdio>
#include <exception>
#include <string>

#include "common/util/process.h"
#include "client/lfload/load_report.h"
#include "client/lfload/load_runner.h"
#include "client/lfload/server_probe.h"
#include "common/util/file.h"
#include "common/util/flag_groups.h"
#include "common/util/flags.h"
#include "common/util/host_port.h"
#include "protocol/framing.h"

namespace {

int Fail(const std::string& what) {
  std::fprintf(stderr, "lfload: %s\n", what.c_str());
  return 1;
}

// lfload's own flags (the rest go to LoadOptions).
struct Args {
  std::string connect = "127.0.0.1:7878", models, metrics_url, trace;
  int server_pid = 0, sample_ms = 250;
  int64_t protocol_version = lf::proto::kProtocolVersion;
  bool json = false, no_preflight = false;
  int64_t seed = 1;
};

int Usage(const std::string& m) {
  std::fprintf(stderr, "lfload: %s\n", m.c_str());
  return 2;
}

// Parses and checks the flags: -1 to go on, else the exit code.
int ParseArgs(int argc, char** argv, lf::load::LoadOptions* o, Args* a) {
  lf::Flags f("lfload",
              "Load test for lfserve: N concurrent client sessions, each connecting, subscribing to a model and\n"
              "reading its stream (counting, or decoding with --decode). Connects only to --connect (loopback\n"
              "unless --allow-remote) and scrapes only --metrics-url. Exit 0 when every stream completed, 1 when\n"
              "any failed or was unfinished at --duration, 2 on bad flags.");
  lf::AddConnectFlags(&f, &a->connect, &o->access_token);
  f.Add("--model", &a->models, "model(s) to stream: NAME, NAME,NAME or NAME:WEIGHT,NAME:WEIGHT (a weighted mix)");
  f.Add("--clients", &o->clients, "concurrent client sessions");
  f.Add("--duration", &o->duration_s, "bound on time, seconds: whatever is open then is closed (unfinished)");
  f.Add("--ramp-up", &o->ramp_up_s, "seconds over which the clients start (client i at i*ramp/clients)");
  f.Add("--repeat", &o->repeat, "a client that completes connects again and streams anew until --duration");
  f.Add("--hold", &o->hold, "keep each connection open after its stream completes, until --duration");
  f.Add("--max-level", &o->max_level, "deepest level to subscribe to (-1: all); a streaming prefix");
  f.Add("--decode", &o->decode, "check each chunk's CRC-32C and decompress it (otherwise only count)");
  f.Add("--view-updates", &o->view_updates_hz, "send this many view updates per second while streaming (0: none)");
  f.Add("--threads", &o->threads, "I/O threads of lfload (sessions are spread over them)");
  f.Add("--connect-timeout-ms", &o->connect_timeout_ms, "per-connection connect timeout");
  f.Add("--reconnect-attempts", &o->reconnect_attempts,
        "a stream whose connection drops (or that a server sends away: SHUTTING_DOWN, LIMIT, TIMEOUT, INTERNAL)\n"
        "reconnects and resumes with the chunks it holds; give up after this many consecutive connections\n"
        "without a new chunk (0: never reconnect)");
  f.Add("--reconnect-backoff-ms", &o->reconnect_backoff_ms, "wait before a reconnect; doubles per failure, up to 2 s");
  f.Add("--io-timeout-ms", &o->io_timeout_ms, "silence on an open stream that counts as a dropped connection (0: none)");
  f.Add("--receive-buffer-bytes", &o->receive_buffer_bytes,
        "SO_RCVBUF per connection (0: the OS default): a small one keeps most of a stream on the server's side");
  f.Add("--protocol-version", &a->protocol_version,
        "protocol version of the Hello: 2 (a 2SP model's codebooks come after level 0, in a HeaderRest) or 1\n"
        "(the whole model header in StreamStart, as older clients)");
  f.Add("--verify-dir", &o->verify_dir,
        "compare every chunk received (and the header) byte for byte with DIR/NAME.lfm (the served files)");
  f.Add("--seed", &a->seed, "seed of the model mix");
  f.Add("--metrics-url", &a->metrics_url, "lfserve's metrics endpoint, http://HOST:PORT/metrics: scraped before, during, after");
  f.Add("--server-pid", &a->server_pid, "lfserve's pid on this machine: CPU and RSS from /proc/<pid>");
  f.Add("--sample-ms", &a->sample_ms, "server sampling interval during the run");
  f.Add("--allow-remote", &o->allow_remote, "allow a --connect address that is not loopback");
  f.Add("--no-preflight", &a->no_preflight, "skip the catalog check (one extra session) before the run");
  f.Add("--json", &a->json, "print one JSON object instead of the table");
  f.Add("--trace", &a->trace, "write one CSV row per stream to this file (times in ms since its connect began)");
  f.Require("--model");
  if (int rc = f.ParseOrExit(argc, argv); rc >= 0) return rc;
  o->seed = static_cast<uint64_t>(a->seed);
  if (!lf::SplitHostPort(a->connect, &o->host, &o->port).ok() || o->port == 0)
    return Usage("--connect must be HOST:PORT with a port in 1..65535, got '" + a->connect + "'");
  auto mix = lf::load::ParseModelMix(a->models);
  if (!mix.ok()) return Usage(mix.status().message());
  o->models = std::move(mix).value();
  if (o->clients < 1 || o->clients > 1000000) return Usage("--clients must be in 1..1000000");
  if (!(o->duration_s > 0)) return Usage("--duration must be > 0 seconds");
  if (!(o->ramp_up_s >= 0)) return Usage("--ramp-up must be >= 0 seconds");
  if (o->threads < 1 || o->threads > 64) return Usage("--threads must be in 1..64");
  if (!(o->view_updates_hz >= 0 && o->view_updates_hz <= 1000)) return Usage("--view-updates must be in 0..1000 Hz");
  if (o->connect_timeout_ms < 1) return Usage("--connect-timeout-ms must be positive");
  if (o->reconnect_attempts < 0 || o->reconnect_attempts > 1000) return Usage("--reconnect-attempts must be in 0..1000");
  if (o->reconnect_backoff_ms < 1 || o->reconnect_backoff_ms > 60000) return Usage("--reconnect-backoff-ms must be in 1..60000");
  if (o->io_timeout_ms < 0) return Usage("--io-timeout-ms must be >= 0");
  if (o->receive_buffer_bytes < 0 || o->receive_buffer_bytes > (1 << 30)) return Usage("--receive-buffer-bytes must be in 0..1073741824");
  if (o->max_level < -1 || o->max_level > 31) return Usage("--max-level must be -1..31");
  if (a->sample_ms < 10) return Usage("--sample-ms must be at least 10");
  if (a->protocol_version < lf::proto::kMinProtocolVersion || a->protocol_version > lf::proto::kProtocolVersion) {
    return Usage("--protocol-version must be " + std::to_string(lf::proto::kMinProtocolVersion) + ".." +
                 std::to_string(lf::proto::kProtocolVersion));
  }
  o->protocol_version = static_cast<uint32_t>(a->protocol_version);
  if (a->server_pid < 0) return Usage("--server-pid must be a pid");

  if (!a->metrics_url.empty()) {
    auto u = lf::load::ParseHttpUrl(a->metrics_url);
    if (!u.ok()) return Usage(u.status().message());
    if (!o->allow_remote && !lf::load::IsLoopbackHost(u->host)) {
      return Fail("--metrics-url host '" + u->host + "' is not a loopback address; pass --allow-remote to scrape it");
    }
  }
  return -1;
}

// --trace: one CSV row per stream.
lf::Status WriteTrace(const std::string& path, const lf::load::LoadOptions& o, const lf::load::LoadResult& r) {
  std::string csv = "client,model,start_s,outcome,connect_ms,welcome_ms,first_level_ms,complete_ms,end_ms,bytes,chunks,error\n";
  for (const lf::load::StreamRecord& s : r.streams) {
    char b[512];
    std::snprintf(b, sizeof b, "%d,%s,%.6f,%s,%.3f,%.3f,%.3f,%.3f,%.3f,%llu,%llu,", s.client,
                  o.models[static_cast<size_t>(s.model)].name.c_str(), s.start_s,
                  s.outcome == lf::load::Outcome::kCompleted ? "completed"
                  : s.outcome == lf::load::Outcome::kError   ? "error"
                                                             : "unfinished",
                  s.connect_ms, s.welcome_ms, s.first_level_ms, s.complete_ms, s.end_ms,
                  static_cast<unsigned long long>(s.bytes), static_cast<unsigned long long>(s.chunks));
    std::string err = s.error;
    for (char& c : err)
      if (c == ',' || c == '\n' || c == '"') c = ' ';
    csv += b + err + "\n";
  }
  return lf::WriteFileAtomic(path, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(csv.data()), csv.size()));
}

int Run(int argc, char** argv) {
  lf::load::LoadOptions o;
  Args a;
  if (int rc = ParseArgs(argc, argv, &o, &a); rc >= 0) return rc;
  int fd_limit = lf::RaiseFdLimit();
  int needed = o.clients + 64;
  if (needed > fd_limit) {
    return Fail("--clients " + std::to_string(o.clients) + " needs about " + std::to_string(needed) +
                " file descriptors but RLIMIT_NOFILE is " + std::to_string(fd_limit) + " (hard limit reached)");
  }

  if (!a.no_preflight) {
    auto cat = lf::load::Preflight(o);
    if (!cat.ok()) return Fail(cat.status().message());
  }
  lf::load::ServerProbe probe(a.metrics_url, a.server_pid, a.sample_ms);
  if (probe.enabled()) {
    if (lf::Status s = probe.Begin(); !s.ok()) return Fail(s.message());
    probe.StartSampling();
  }
  auto result = lf::load::RunLoad(o);
  if (probe.enabled()) {
    if (lf::Status s = probe.End(); !s.ok()) return Fail("after the run: " + s.message());
  }
  if (!result.ok()) return Fail(result.status().message());

  rusage ru{};
  ::getrusage(RUSAGE_SELF, &ru);
  lf::load::ReportContext ctx;
  ctx.target = a.connect;
  ctx.fd_limit = fd_limit;
  ctx.client_cpu_seconds = ru.ru_utime.tv_sec + ru.ru_utime.tv_usec / 1e6 + ru.ru_stime.tv_sec + ru.ru_stime.tv_usec / 1e6;
  ctx.client_max_rss_bytes = static_cast<double>(ru.ru_maxrss) * 1024;
  ctx.probe = &probe;
  nlohmann::json report = lf::load::BuildReport(o, *result, ctx);
  if (!a.trace.empty()) {
    if (lf::Status st = WriteTrace(a.trace, o, *result); !st.ok()) return Fail(st.message());
  }
  if (a.json) {
    std::printf("%s\n", report.dump().c_str());
  } else {
    std::fputs(lf::load::FormatReport(report).c_str(), stdout);
  }
  size_t bad = report["errors"].get<size_t>() + report["unfinished"].get<size_t>();
  if (bad > 0) {
    std::string first = report["error_kinds"].empty() ? "" : report["error_kinds"].begin().key();
    std::fprintf(stderr, "lfload: %zu of %zu streams did not complete%s%s\n", bad, report["streams"].get<size_t>(),
                 first.empty() ? "" : "; first: ", first.c_str());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lfload: error: %s\n", e.what());
    return 1;
  }
}
