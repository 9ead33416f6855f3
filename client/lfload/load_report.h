// lfload's report: percentiles of the per-stream times, totals, the server's
// figures from its metrics / /proc, as one JSON object or a human table.
//
// JSON keys (stable; tools/eval/plots and tests read them):
//   clients, streams, completed, errors, unfinished, elapsed_s, active_s,
//   ttfl_ms {p50,p95,p99,max,mean,n}, ttc_ms {...}, connect_ms {...},
//   level_ms [{level, p50, p99, n}], bytes_received, chunks, chunk_data_bytes,
//   raw_bytes, throughput_mbps (megabits/s of bytes read over active_s),
//   error_kinds {text: count}, per_model {name: {...}}, client {...},
//   server {...} when a probe ran: cpu_seconds, cpu_percent, rss_bytes_before,
//   rss_bytes_peak, rss_bytes_after, rss_per_client_bytes, samples [...],
//   metrics_delta {name: after - before}, phases_ms {histogram: {n, mean,
//   p50_le, p99_le}} (lfserve's way-to-level-0 histograms over the run: the
//   bucket bound at or below which half / 99% fell; +Inf is JSON null).
//   The client's side of that way: connect_ms, hello_sent_ms, welcome_ms,
//   stream_start_ms, first_chunk_ms, ttfl_ms (each from the stream's connect
//   start), launch_lag_ms (how late lfload began the stream after its plan).
#pragma once

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "client/lfload/load_runner.h"
#include "client/lfload/server_probe.h"

namespace lf::load {

struct Percentiles {
  double p50 = 0, p95 = 0, p99 = 0, max = 0, mean = 0;
  size_t n = 0;
};
// Nearest-rank percentiles of the values (negative values are ignored).
Percentiles ComputePercentiles(std::vector<double> values);

struct ReportContext {
  std::string target;          // host:port
  int fd_limit = 0;            // RLIMIT_NOFILE after raising it
  double client_cpu_seconds = 0;
  double client_max_rss_bytes = 0;
  const ServerProbe* probe = nullptr;  // null or not enabled: no server section
};

// A Prometheus histogram NAME (NAME_bucket{le="..."}, NAME_sum, NAME_count)
// over a run: after - before. n == 0 when the histogram is absent.
struct HistogramDelta {
  size_t n = 0;
  double mean = 0, p50_le = 0, p99_le = 0;  // the bucket bound reached by half / 99%
};
HistogramDelta DeltaHistogram(const MetricMap& before, const MetricMap& after, const std::string& name);

nlohmann::json BuildReport(const LoadOptions& o, const LoadResult& r, const ReportContext& ctx);
// The human table of the same figures.
std::string FormatReport(const nlohmann::json& report);

}  // namespace lf::load
