#include "client/lfload/load_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

namespace lf::load {
namespace {

nlohmann::json ToJson(const Percentiles& p) {
  return {{"p50", p.p50}, {"p95", p.p95}, {"p99", p.p99}, {"max", p.max}, {"mean", p.mean}, {"n", p.n}};
}

double Round3(double v) { return std::round(v * 1000) / 1000; }

// Counter families lfload compares with its own counts.
const char* kDeltaMetrics[] = {
    "lfserve_sessions_total",        "lfserve_bytes_sent_total",        "lfserve_bytes_received_total",
    "lfserve_chunks_sent_total",     "lfserve_streams_started_total",   "lfserve_streams_completed_total",
    "lfserve_streams_cancelled_total",
};

// lfserve's histograms of the way to level 0 (milliseconds).
const char* kPhaseHistograms[] = {"accept_queue_ms", "accept_to_hello_ms", "hello_to_welcome_ms",
                                  "subscribe_to_level0_ms", "accept_to_level0_ms"};

}  // namespace

HistogramDelta DeltaHistogram(const MetricMap& before, const MetricMap& after, const std::string& name) {
  HistogramDelta h;
  auto value = [](const MetricMap& m, const std::string& k) {
    auto it = m.find(k);
    return it == m.end() ? 0.0 : it->second;
  };
  const std::string prefix = name + "_bucket{le=\"";
  std::vector<std::pair<double, double>> buckets;  // upper bound, cumulative count in the run
  for (auto it = after.lower_bound(prefix); it != after.end() && it->first.rfind(prefix, 0) == 0; ++it) {
    std::string le = it->first.substr(prefix.size());
    le = le.substr(0, le.find('"'));
    double bound = le == "+Inf" ? INFINITY : std::atof(le.c_str());
    buckets.emplace_back(bound, it->second - value(before, it->first));
  }
  std::sort(buckets.begin(), buckets.end());
  double n = value(after, name + "_count") - value(before, name + "_count");
  if (buckets.empty() || !(n > 0)) return h;
  h.n = static_cast<size_t>(n);
  h.mean = (value(after, name + "_sum") - value(before, name + "_sum")) / n;
  auto rank = [&](double q) -> double {
    const double want = std::ceil(q * n);
    for (const auto& [bound, count] : buckets)
      if (count >= want) return bound;
    return INFINITY;
  };
  h.p50_le = rank(0.5);
  h.p99_le = rank(0.99);
  return h;
}

Percentiles ComputePercentiles(std::vector<double> v) {
  v.erase(std::remove_if(v.begin(), v.end(), [](double x) { return !(x >= 0); }), v.end());
  Percentiles p;
  p.n = v.size();
  if (v.empty()) return p;
  std::sort(v.begin(), v.end());
  auto rank = [&](double q) {
    size_t k = static_cast<size_t>(std::ceil(q / 100.0 * static_cast<double>(v.size())));
    return v[std::min(v.size() - 1, k == 0 ? 0 : k - 1)];
  };
  p.p50 = rank(50);
  p.p95 = rank(95);
  p.p99 = rank(99);
  p.max = v.back();
  double sum = 0;
  for (double x : v) sum += x;
  p.mean = sum / static_cast<double>(v.size());
  return p;
}

namespace {

using nlohmann::json;

// Counts `text` under its first 160 characters (the text before any per-stream
// numbers get too specific), for at most 20 different kinds.
void CountKind(std::map<std::string, size_t>* kinds, const std::string& text) {
  if (text.empty()) return;
  std::string k = text.substr(0, 160);
  if (kinds->size() < 20 || kinds->count(k)) ++(*kinds)[k];
}

// The streams' outcomes, sums and per-phase times, over all streams and per model.
struct Tally {
  size_t completed = 0, errors = 0, unfinished = 0;
  uint64_t bytes = 0, chunks = 0, data = 0, raw = 0, views = 0, reconnects = 0, reconnected = 0, verified = 0;
  std::map<std::string, size_t> kinds, reconnect_kinds;
  std::vector<double> ttfl, ttc, conn, welcome, start, first_chunk, hello_sent, launch_lag;
  std::vector<std::vector<double>> level;
  struct PerModel {
    size_t completed = 0, errors = 0, unfinished = 0;
    std::vector<double> ttfl, ttc;
  };
  std::vector<PerModel> pm;
};

Tally TallyStreams(const LoadOptions& o, const LoadResult& r) {
  Tally t;
  size_t max_levels = 0;
  for (const StreamRecord& s : r.streams) max_levels = std::max(max_levels, s.level_ms.size());
  t.level.resize(max_levels);
  t.pm.resize(o.models.size());
  for (const StreamRecord& s : r.streams) {
    Tally::PerModel& m = t.pm[static_cast<size_t>(s.model)];
    switch (s.outcome) {
      case Outcome::kCompleted: ++t.completed; ++m.completed; break;
      case Outcome::kError: ++t.errors; ++m.errors; break;
      case Outcome::kUnfinished: ++t.unfinished; ++m.unfinished; break;
    }
    CountKind(&t.kinds, s.error);
    t.reconnects += s.reconnects;
    t.reconnected += s.reconnects > 0;
    t.verified += s.verified_chunks;
    CountKind(&t.reconnect_kinds, s.reconnect_cause);
    t.bytes += s.bytes;
    t.chunks += s.chunks;
    t.data += s.chunk_data_bytes;
    t.raw += s.raw_bytes;
    t.views += s.view_updates;
    t.ttfl.push_back(s.first_level_ms);
    t.conn.push_back(s.connect_ms);
    t.hello_sent.push_back(s.hello_sent_ms);
    t.launch_lag.push_back(s.launch_lag_ms);
    t.welcome.push_back(s.welcome_ms);
    t.start.push_back(s.stream_start_ms);
    t.first_chunk.push_back(s.first_chunk_ms);
    if (s.outcome == Outcome::kCompleted) {
      t.ttc.push_back(s.complete_ms);
      m.ttc.push_back(s.complete_ms);
    }
    m.ttfl.push_back(s.first_level_ms);
    for (size_t l = 0; l < s.level_ms.size(); ++l) t.level[l].push_back(s.level_ms[l]);
  }
  return t;
}

json KindsJson(const std::map<std::string, size_t>& kinds) {
  json j = json::object();
  for (const auto& [k, n] : kinds) j[k] = n;
  return j;
}

// The client side's keys: outcomes, times, volumes, options, per model.
void AddStreamKeys(const LoadOptions& o, const LoadResult& r, const Tally& t, json* out) {
  json& j = *out;
  j["clients"] = o.clients;
  j["streams"] = r.streams.size();
  j["completed"] = t.completed;
  j["errors"] = t.errors;
  j["unfinished"] = t.unfinished;
  j["elapsed_s"] = Round3(r.elapsed_s);
  j["active_s"] = Round3(r.active_s);
  j["ttfl_ms"] = ToJson(ComputePercentiles(t.ttfl));
  j["ttc_ms"] = ToJson(ComputePercentiles(t.ttc));
  j["connect_ms"] = ToJson(ComputePercentiles(t.conn));
  // The first level's way, step by step (every time from the stream's connect start).
  j["welcome_ms"] = ToJson(ComputePercentiles(t.welcome));
  j["stream_start_ms"] = ToJson(ComputePercentiles(t.start));
  j["first_chunk_ms"] = ToJson(ComputePercentiles(t.first_chunk));
  j["hello_sent_ms"] = ToJson(ComputePercentiles(t.hello_sent));
  j["launch_lag_ms"] = ToJson(ComputePercentiles(t.launch_lag));  // lfload's own loop: began this late
  json lv = json::array();
  for (size_t l = 0; l < t.level.size(); ++l) {
    Percentiles p = ComputePercentiles(t.level[l]);
    lv.push_back({{"level", l}, {"p50", p.p50}, {"p99", p.p99}, {"n", p.n}});
  }
  j["level_ms"] = lv;
  j["bytes_received"] = t.bytes;
  j["chunks"] = t.chunks;
  j["chunk_data_bytes"] = t.data;
  j["raw_bytes"] = t.raw;
  j["view_updates_sent"] = t.views;
  j["throughput_mbps"] = Round3(static_cast<double>(t.bytes) * 8 / 1e6 / std::max(r.active_s, 1e-6));
  j["peak_open_connections"] = r.peak_open;
  // Connections opened again after a drop or a retryable server error (the
  // stream resumed with what it held), over all streams.
  j["reconnects"] = t.reconnects;
  j["streams_reconnected"] = t.reconnected;
  j["reconnect_kinds"] = KindsJson(t.reconnect_kinds);  // the first cause per stream that reconnected
  j["verified_chunks"] = t.verified;  // identical to the model file (--verify-dir)
  j["error_kinds"] = KindsJson(t.kinds);
  j["options"] = {{"duration_s", o.duration_s}, {"ramp_up_s", o.ramp_up_s},   {"repeat", o.repeat},
                  {"hold", o.hold},             {"threads", o.threads},       {"max_level", o.max_level},
                  {"decode", o.decode},         {"view_updates_hz", o.view_updates_hz},
                  {"reconnect_attempts", o.reconnect_attempts}, {"io_timeout_ms", o.io_timeout_ms},
                  {"verify", !o.verify_dir.empty()}};
  j["per_model"] = json::object();
  for (size_t i = 0; i < o.models.size(); ++i) {
    Percentiles a = ComputePercentiles(t.pm[i].ttfl), b = ComputePercentiles(t.pm[i].ttc);
    j["per_model"][o.models[i].name] = {{"weight", o.models[i].weight},
                                        {"completed", t.pm[i].completed},
                                        {"errors", t.pm[i].errors},
                                        {"unfinished", t.pm[i].unfinished},
                                        {"ttfl_p99_ms", a.p99},
                                        {"ttc_p99_ms", b.p99}};
  }
}

// The server's /proc figures over the run (CPU, RSS before, peak, after).
void AddProcKeys(const LoadOptions& o, const ServerSample& b, const ServerSample& a,
                 const std::vector<ServerSample>& samples, json* srv) {
  double peak = std::max(a.rss_bytes, b.rss_bytes);
  for (const auto& s : samples) peak = std::max(peak, s.rss_bytes);
  double cpu = a.cpu_seconds - b.cpu_seconds;
  double span = std::max(a.t - b.t, 1e-6);
  (*srv)["cpu_seconds"] = Round3(cpu);
  (*srv)["cpu_percent"] = Round3(100 * cpu / span);
  (*srv)["rss_bytes_before"] = b.rss_bytes;
  (*srv)["rss_bytes_peak"] = peak;
  (*srv)["rss_bytes_after"] = a.rss_bytes;
  (*srv)["rss_per_client_bytes"] = Round3((peak - b.rss_bytes) / std::max(1, o.clients));
}

// The server's metrics over the run: counter deltas, the way to level 0, the
// peak of active sessions.
void AddMetricsKeys(const ServerSample& b, const ServerSample& a, const std::vector<ServerSample>& samples,
                    json* srv) {
  json d = json::object();
  for (const char* name : kDeltaMetrics) {
    auto x = a.metrics.find(name), y = b.metrics.find(name);
    if (x != a.metrics.end() && y != b.metrics.end()) d[name] = x->second - y->second;
  }
  double errs = 0;
  for (const auto& [k, v] : a.metrics) {
    if (k.rfind("lfserve_errors_total", 0) == 0 || k.rfind("lfserve_connections_rejected_total", 0) == 0) {
      auto y = b.metrics.find(k);
      double dv = v - (y == b.metrics.end() ? 0 : y->second);
      if (dv != 0) d[k] = dv;
      if (k.rfind("lfserve_errors_total", 0) == 0) errs += dv;
    }
  }
  d["lfserve_errors_total(all codes)"] = errs;
  (*srv)["metrics_delta"] = d;
  json phases = json::object();
  for (const char* name : kPhaseHistograms) {
    HistogramDelta h = DeltaHistogram(b.metrics, a.metrics, std::string("lfserve_") + name);
    if (h.n > 0) {
      phases[name] = {{"n", h.n}, {"mean", Round3(h.mean)}, {"p50_le", h.p50_le}, {"p99_le", h.p99_le}};
    }
  }
  (*srv)["phases_ms"] = phases;
  double peak_sessions = 0;
  for (const auto& s : samples) {
    auto it = s.metrics.find("lfserve_sessions_active");
    if (it != s.metrics.end()) peak_sessions = std::max(peak_sessions, it->second);
  }
  (*srv)["sessions_active_peak"] = peak_sessions;
}

json ServerJson(const LoadOptions& o, const ServerProbe& probe) {
  const ServerSample& b = probe.before();
  const ServerSample& a = probe.after();
  std::vector<ServerSample> samples = probe.samples();
  json srv;
  if (b.has_proc && a.has_proc) AddProcKeys(o, b, a, samples, &srv);
  if (b.has_metrics && a.has_metrics) AddMetricsKeys(b, a, samples, &srv);
  json ss = json::array();
  for (const auto& s : samples) {
    json e = {{"t", Round3(s.t)}};
    if (s.has_proc) {
      e["cpu_seconds"] = Round3(s.cpu_seconds - b.cpu_seconds);
      e["rss_bytes"] = s.rss_bytes;
    }
    auto it = s.metrics.find("lfserve_sessions_active");
    if (it != s.metrics.end()) e["sessions_active"] = it->second;
    ss.push_back(e);
  }
  srv["samples"] = ss;
  return srv;
}

}  // namespace

nlohmann::json BuildReport(const LoadOptions& o, const LoadResult& r, const ReportContext& ctx) {
  json j;
  j["target"] = ctx.target;
  AddStreamKeys(o, r, TallyStreams(o, r), &j);
  j["client"] = {{"cpu_seconds", Round3(ctx.client_cpu_seconds)},
                 {"max_rss_bytes", ctx.client_max_rss_bytes},
                 {"decode_seconds", Round3(r.decode_seconds)},
                 {"fd_limit", ctx.fd_limit}};
  if (ctx.probe && ctx.probe->enabled()) j["server"] = ServerJson(o, *ctx.probe);
  return j;
}

std::string FormatReport(const nlohmann::json& j) {
  std::string o;
  char line[256];
  auto row = [&](const char* name, const nlohmann::json& p) {
    std::snprintf(line, sizeof(line), "  %-18s %9.1f %9.1f %9.1f %9.1f %7zu\n", name, p["p50"].get<double>(),
                  p["p95"].get<double>(), p["p99"].get<double>(), p["max"].get<double>(), p["n"].get<size_t>());
    o += line;
  };
  std::snprintf(line, sizeof(line), "lfload -> %s: %d clients, %zu streams: %zu completed, %zu errors, %zu unfinished\n",
                j["target"].get<std::string>().c_str(), j["clients"].get<int>(), j["streams"].get<size_t>(),
                j["completed"].get<size_t>(), j["errors"].get<size_t>(), j["unfinished"].get<size_t>());
  o += line;
  std::snprintf(line, sizeof(line), "  %-18s %9s %9s %9s %9s %7s\n", "ms", "p50", "p95", "p99", "max", "n");
  o += line;
  row("connect", j["connect_ms"]);
  row("first level", j["ttfl_ms"]);
  row("complete", j["ttc_ms"]);
  std::snprintf(line, sizeof(line), "  received %llu bytes (%llu chunks) in %.3f s: %.1f Mbit/s; peak %d open\n",
                static_cast<unsigned long long>(j["bytes_received"].get<uint64_t>()),
                static_cast<unsigned long long>(j["chunks"].get<uint64_t>()), j["active_s"].get<double>(),
                j["throughput_mbps"].get<double>(), j["peak_open_connections"].get<int>());
  o += line;
  if (j.value("reconnects", uint64_t{0}) > 0) {
    std::snprintf(line, sizeof(line), "  %llu reconnects (%llu streams resumed)\n",
                  static_cast<unsigned long long>(j["reconnects"].get<uint64_t>()),
                  static_cast<unsigned long long>(j["streams_reconnected"].get<uint64_t>()));
    o += line;
    for (const auto& [k, v] : j["reconnect_kinds"].items()) {
      std::snprintf(line, sizeof(line), "  reconnect x%zu: %s\n", v.get<size_t>(), k.c_str());
      o += line;
    }
  }
  if (j.value("verified_chunks", uint64_t{0}) > 0) {
    std::snprintf(line, sizeof(line), "  %llu chunks identical to the model files\n",
                  static_cast<unsigned long long>(j["verified_chunks"].get<uint64_t>()));
    o += line;
  }
  std::snprintf(line, sizeof(line), "  lfload: %.2f s CPU, %.1f MiB max RSS\n", j["client"]["cpu_seconds"].get<double>(),
                j["client"]["max_rss_bytes"].get<double>() / 1048576.0);
  o += line;
  if (j.contains("server")) {
    const auto& s = j["server"];
    if (s.contains("cpu_seconds")) {
      std::snprintf(line, sizeof(line),
                    "  server: %.2f s CPU (%.0f%%), RSS %.1f -> peak %.1f MiB (%.0f bytes per client)\n",
                    s["cpu_seconds"].get<double>(), s["cpu_percent"].get<double>(),
                    s["rss_bytes_before"].get<double>() / 1048576.0, s["rss_bytes_peak"].get<double>() / 1048576.0,
                    s["rss_per_client_bytes"].get<double>());
      o += line;
    }
    if (s.contains("metrics_delta")) {
      for (const auto& [k, v] : s["metrics_delta"].items()) {
        std::snprintf(line, sizeof(line), "  server %-44s %+.0f\n", k.c_str(), v.get<double>());
        o += line;
      }
    }
  }
  for (const auto& [k, v] : j["error_kinds"].items()) {
    std::snprintf(line, sizeof(line), "  error x%zu: %s\n", v.get<size_t>(), k.c_str());
    o += line;
  }
  return o;
}

}  // namespace lf::load
