// What lfload learns about the server it loads: lfserve's Prometheus metrics
// endpoint (scraped over plain HTTP/1.0 with POSIX sockets) and, given the
// server's pid on this machine, its CPU time and resident memory from /proc.
// A sampler thread takes snapshots before, during and after a run.
//
// The metrics text format (Prometheus exposition 0.0.4) is outside data:
// ParsePrometheusText accepts "name value", "name{labels} value" and an
// optional timestamp, skips '#' lines and blank lines, and refuses anything
// else with a message naming the line.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "common/util/status.h"

namespace lf::load {

// "name" or "name{labels}" (labels verbatim) -> value.
using MetricMap = std::map<std::string, double>;

StatusOr<MetricMap> ParsePrometheusText(const std::string& text);

struct HttpUrl {
  std::string host;
  uint16_t port = 80;
  std::string path = "/";
};
// "http://HOST:PORT/PATH" (HOST may be "[v6]"); https and anything else refused.
StatusOr<HttpUrl> ParseHttpUrl(const std::string& url);

// True when every address `host` resolves to is a loopback address.
bool IsLoopbackHost(const std::string& host);

// Parses a whole HTTP/1.x response: the status must be 200; returns the body.
StatusOr<std::string> ParseHttpResponse(const std::string& response);

// GET url; the whole body (at most 8 MiB) within timeout_ms.
StatusOr<std::string> HttpGet(const HttpUrl& url, int timeout_ms);

struct ProcStat {
  double cpu_seconds = 0;  // user + system
  uint64_t rss_bytes = 0;  // VmRSS
  uint64_t hwm_bytes = 0;  // VmHWM (peak RSS)
};
// From /proc/<pid>/stat and /proc/<pid>/status.
StatusOr<ProcStat> ReadProcStat(int pid);
// Parses the text of /proc/<pid>/stat and /proc/<pid>/status.
StatusOr<ProcStat> ParseProcStat(const std::string& stat, const std::string& status, long clock_ticks);

struct ServerSample {
  double t = 0;                 // seconds since the probe started
  bool has_metrics = false;
  MetricMap metrics;
  bool has_proc = false;        // cpu/rss known (from /proc or process_* metrics)
  double cpu_seconds = 0;
  double rss_bytes = 0;
};

class ServerProbe {
 public:
  // Either may be empty / <= 0; at least one must be given to be useful.
  ServerProbe(std::string metrics_url, int server_pid, int interval_ms);
  ~ServerProbe();  // stops the sampler

  // Checks the URL and takes the "before" snapshot: errors if the endpoint or
  // the pid cannot be read, so a run never starts with a broken probe.
  Status Begin();
  void StartSampling();
  // Stops the sampler and takes the "after" snapshot.
  Status End();

  bool enabled() const { return !url_text_.empty() || pid_ > 0; }
  const ServerSample& before() const { return before_; }
  const ServerSample& after() const { return after_; }
  std::vector<ServerSample> samples() const;  // during the run

 private:
  StatusOr<ServerSample> Take();

  std::string url_text_;
  HttpUrl url_;
  int pid_;
  int interval_ms_;
  double t0_ = 0;
  ServerSample before_, after_;
  mutable std::mutex mu_;
  std::vector<ServerSample> samples_;  // guarded by mu_
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

double NowSeconds();  // steady clock

}  // namespace lf::load
