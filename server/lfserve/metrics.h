// Server-wide counters and gauges, rendered in Prometheus's text exposition
// format (version 0.0.4) by the metrics endpoint. Lock-free: sessions update
// them from any thread.
//
// Names (all prefixed lfserve_):
//   sessions_active (gauge), sessions_total, connections_rejected_total{reason},
//   bytes_sent_total, bytes_received_total, chunks_sent_total,
//   streams_started_total, streams_completed_total, streams_cancelled_total,
//   errors_total{code}, send_queue_bytes (gauge, all sessions),
//   send_queue_bytes_max (gauge, the largest seen in one session), models (gauge),
//   models_skipped (gauge), catalog_reloads_total,
//   newcomers (gauge: sessions whose stream has not yet sent level 0),
//   newcomer_yields_total (writes capped at newcomer_yield_bytes because
//   newcomers were waiting), newcomer_yield_write_bytes_max (gauge, the
//   largest such write), newcomers_expired_total (newcomer_timeout_ms passed),
//   view_updates_total (ViewUpdates received for the active stream),
//   view_updates_applied_total (views that reordered a stream),
//   view_updates_coalesced_total (replaced by a later one before taking effect),
//   view_updates_unseen_total (took effect but saw none of the sphere: order kept),
//   send_writable_waits_total (times a writer waited for TCP_NOTSENT_LOWAT),
//   client_read_pauses_total (max_client_messages_per_second reached),
//   ready (gauge: 0 loading the catalog, 1 ready, 2 draining after SIGTERM;
//   GET /ready answers 200 only for 1),
//   the way to level 0, histograms in milliseconds (_bucket{le}, _sum, _count),
//   one observation per session (per stream for the last two):
//     accept_queue_ms      the handshake's last ACK to accept() (TCP_INFO
//                          tcpi_last_ack_recv: the kernel's accept queue, in
//                          jiffies, a few ms resolution)
//     accept_to_hello_ms   accept() to the Hello parsed
//     hello_to_welcome_ms  Hello parsed to the write carrying Welcome done
//     subscribe_to_level0_ms  Subscribe parsed to the write carrying
//                          LevelComplete(0) done (StreamStart and level 0's chunks)
//     accept_to_level0_ms  accept() to that same write done
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <cstdint>
#include <string>

#include "protocol/lfproto.pb.h"

namespace lf::serve {

enum class Readiness : int64_t { kLoading = 0, kReady = 1, kDraining = 2 };

enum class RejectReason { kMaxClients = 0, kPerAddress, kShuttingDown, kCount };

// A fixed-bucket histogram of milliseconds, lock-free.
struct MsHistogram {
  static constexpr std::array<double, 14> kBounds = {1, 2, 5, 10, 20, 50, 100, 150, 200, 300, 500, 1000, 2000, 5000};
  std::array<std::atomic<uint64_t>, kBounds.size() + 1> counts{};  // the last: above every bound
  std::atomic<uint64_t> sum_us{0};
  void Observe(double ms) {
    size_t i = 0;
    while (i < kBounds.size() && ms > kBounds[i]) ++i;
    counts[i].fetch_add(1, std::memory_order_relaxed);
    sum_us.fetch_add(static_cast<uint64_t>(std::max(0.0, ms) * 1000), std::memory_order_relaxed);
  }
};

struct Metrics {
  std::atomic<int64_t> sessions_active{0};
  std::atomic<uint64_t> sessions_total{0};
  std::array<std::atomic<uint64_t>, static_cast<size_t>(RejectReason::kCount)> rejected{};
  std::atomic<uint64_t> bytes_sent{0}, bytes_received{0}, chunks_sent{0};
  std::atomic<uint64_t> streams_started{0}, streams_completed{0}, streams_cancelled{0};
  static constexpr int kErrorCodes = 16;
  std::array<std::atomic<uint64_t>, kErrorCodes> errors{};
  std::atomic<int64_t> send_queue_bytes{0};
  std::atomic<int64_t> send_queue_bytes_max{0};
  std::atomic<int64_t> models{0}, models_skipped{0};
  std::atomic<uint64_t> catalog_reloads{0};
  std::atomic<int64_t> newcomers{0};
  std::atomic<uint64_t> newcomer_yields{0}, newcomers_expired{0};
  std::atomic<int64_t> newcomer_yield_write_bytes_max{0};
  std::atomic<uint64_t> view_updates{0}, view_updates_applied{0}, view_updates_coalesced{0}, view_updates_unseen{0};
  std::atomic<uint64_t> writable_waits{0}, read_pauses{0};
  std::atomic<int64_t> ready{static_cast<int64_t>(Readiness::kLoading)};
  MsHistogram accept_queue_ms, accept_to_hello_ms, hello_to_welcome_ms, subscribe_to_level0_ms, accept_to_level0_ms;

  void CountError(proto::ErrorCode code) {
    int c = static_cast<int>(code);
    errors[c >= 0 && c < kErrorCodes ? c : 0].fetch_add(1, std::memory_order_relaxed);
  }
  void NoteQueue(int64_t session_bytes) { NoteMax(send_queue_bytes_max, session_bytes); }
  static void NoteMax(std::atomic<int64_t>& max, int64_t v) {
    int64_t m = max.load(std::memory_order_relaxed);
    while (v > m && !max.compare_exchange_weak(m, v, std::memory_order_relaxed)) {
    }
  }
  std::string RenderPrometheus() const;
};

}  // namespace lf::serve
