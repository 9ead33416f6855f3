#include "server/lfserve/metrics.h"

#include <cstdio>

namespace lf::serve {
namespace {

void Family(std::string* out, const char* name, const char* type, const char* help) {
  *out += "# HELP lfserve_";
  *out += name;
  *out += ' ';
  *out += help;
  *out += "\n# TYPE lfserve_";
  *out += name;
  *out += ' ';
  *out += type;
  *out += '\n';
}

template <class T>
void Sample(std::string* out, const char* name, const T& v, const std::string& labels = "") {
  *out += "lfserve_";
  *out += name;
  if (!labels.empty()) *out += "{" + labels + "}";
  *out += ' ';
  *out += std::to_string(v.load(std::memory_order_relaxed));
  *out += '\n';
}

template <class T>
void One(std::string* out, const char* name, const char* type, const char* help, const T& v) {
  Family(out, name, type, help);
  Sample(out, name, v);
}

void Histogram(std::string* out, const char* name, const char* help, const MsHistogram& h) {
  Family(out, name, "histogram", help);
  uint64_t cumulative = 0;
  char le[32];
  for (size_t i = 0; i <= MsHistogram::kBounds.size(); ++i) {
    cumulative += h.counts[i].load(std::memory_order_relaxed);
    if (i < MsHistogram::kBounds.size()) {
      std::snprintf(le, sizeof le, "%g", MsHistogram::kBounds[i]);
    } else {
      std::snprintf(le, sizeof le, "+Inf");
    }
    *out += "lfserve_";
    *out += name;
    *out += "_bucket{le=\"";
    *out += le;
    *out += "\"} " + std::to_string(cumulative) + "\n";
  }
  char sum[64];
  std::snprintf(sum, sizeof sum, "%.3f", static_cast<double>(h.sum_us.load(std::memory_order_relaxed)) / 1000);
  *out += "lfserve_";
  *out += name;
  *out += "_sum ";
  *out += sum;
  *out += "\nlfserve_";
  *out += name;
  *out += "_count " + std::to_string(cumulative) + "\n";
}

}  // namespace

std::string Metrics::RenderPrometheus() const {
  std::string o;
  One(&o, "sessions_active", "gauge", "Client sessions open now.", sessions_active);
  One(&o, "sessions_total", "counter", "Client sessions accepted.", sessions_total);
  Family(&o, "connections_rejected_total", "counter", "Connections refused by a limit.");
  const char* reasons[] = {"max_clients", "per_address", "shutting_down"};
  for (size_t i = 0; i < rejected.size(); ++i) Sample(&o, "connections_rejected_total", rejected[i], std::string("reason=\"") + reasons[i] + "\"");
  One(&o, "bytes_sent_total", "counter", "Bytes written to clients (frames).", bytes_sent);
  One(&o, "bytes_received_total", "counter", "Bytes read from clients.", bytes_received);
  One(&o, "chunks_sent_total", "counter", "Model chunks sent.", chunks_sent);
  One(&o, "streams_started_total", "counter", "Subscriptions started.", streams_started);
  One(&o, "streams_completed_total", "counter", "Streams that sent everything asked for.", streams_completed);
  One(&o, "streams_cancelled_total", "counter", "Streams ended by Cancel.", streams_cancelled);
  Family(&o, "errors_total", "counter", "Error messages sent, by protocol error code.");
  for (int c = 1; c < kErrorCodes; ++c) {
    if (!proto::ErrorCode_IsValid(c)) continue;
    Sample(&o, "errors_total", errors[c], "code=\"" + proto::ErrorCode_Name(static_cast<proto::ErrorCode>(c)) + "\"");
  }
  One(&o, "send_queue_bytes", "gauge", "Bytes queued for sending, all sessions.", send_queue_bytes);
  One(&o, "send_queue_bytes_max", "gauge", "Largest send queue one session has had.", send_queue_bytes_max);
  One(&o, "models", "gauge", "Models in the catalog.", models);
  One(&o, "models_skipped", "gauge", "Model files refused at the last (re)load.", models_skipped);
  One(&o, "catalog_reloads_total", "counter", "Catalog reloads (SIGHUP).", catalog_reloads);
  One(&o, "ready", "gauge", "0 loading the catalog, 1 ready (GET /ready: 200), 2 draining after SIGTERM.", ready);
  One(&o, "newcomers", "gauge", "Sessions whose stream has not yet sent level 0.", newcomers);
  One(&o, "newcomer_yields_total", "counter", "Writes capped at newcomer_yield_bytes while newcomers waited.",
      newcomer_yields);
  One(&o, "newcomer_yield_write_bytes_max", "gauge", "Largest write made while newcomers waited.",
      newcomer_yield_write_bytes_max);
  One(&o, "newcomers_expired_total", "counter", "Sessions that stopped counting as newcomers by newcomer_timeout_ms.",
      newcomers_expired);
  One(&o, "view_updates_total", "counter", "ViewUpdates received for an active stream.", view_updates);
  One(&o, "view_updates_applied_total", "counter", "Views that reordered a stream.", view_updates_applied);
  One(&o, "view_updates_coalesced_total", "counter",
      "ViewUpdates replaced by a later one before taking effect (view_update_interval_ms).", view_updates_coalesced);
  One(&o, "view_updates_unseen_total", "counter", "Views that saw none of the unit sphere (order kept).",
      view_updates_unseen);
  One(&o, "send_writable_waits_total", "counter",
      "Times a session waited for the kernel to hold fewer than unsent_bytes_low_water unsent bytes.", writable_waits);
  One(&o, "client_read_pauses_total", "counter",
      "Times a session paused reading because its client sent more than max_client_messages_per_second.",
      read_pauses);
  Histogram(&o, "accept_queue_ms", "Handshake completed (its last ACK) to accept(), ms (TCP_INFO, jiffy resolution).",
            accept_queue_ms);
  Histogram(&o, "accept_to_hello_ms", "accept() to the Hello parsed, ms.", accept_to_hello_ms);
  Histogram(&o, "hello_to_welcome_ms", "Hello parsed to the write carrying Welcome done, ms.", hello_to_welcome_ms);
  Histogram(&o, "subscribe_to_level0_ms",
            "Subscribe parsed to the write carrying LevelComplete(0) done (StreamStart and level 0's chunks), ms.",
            subscribe_to_level0_ms);
  Histogram(&o, "accept_to_level0_ms", "accept() to the write carrying LevelComplete(0) done, ms.",
            accept_to_level0_ms);
  return o;
}

}  // namespace lf::serve
