// A shaped network link between a server and a client process, following a
// bandwidth trace (bandwidth_trace.h). Two implementations:
//
//  * netns: two network namespaces of this run's own (names "lfes-<pid>-<n>-s"
//    and "-c"), joined by a veth pair with a /30 of 10.0.0.0/8 derived from the
//    pid and a counter (unique between parallel runs), each end shaped by a
//    `tc tbf` qdisc (server->client and client->server) whose rate a thread
//    changes (`tc qdisc change ... tbf rate ...`) at each step of the trace.
//    The server runs under `ip netns exec NS_S`, the client under `ip netns
//    exec NS_C`. Needs root, ip(8) and tc(8). Everything is deleted on Stop(),
//    on destruction, at exit and on SIGINT/SIGTERM/SIGHUP (subprocess.h's
//    cleanup registry); namespaces left by a killed run (SIGKILL) are deleted
//    by the next run once their pid is gone.
//  * relay: a user-space TCP relay on 127.0.0.1 that paces bytes in both
//    directions by the same trace (the fallback without root or netns).
//
// The trace's t = 0 is StartClock(), called just before the client starts.
// tc's netem is not available on these kernels, so neither link adds delay.
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/util/status.h"
#include "server/lftool/session/bandwidth_trace.h"

namespace lf::tool {

class ShapedLink {
 public:
  virtual ~ShapedLink() = default;
  virtual std::string kind() const = 0;  // "netns-tbf" or "relay"
  // argv prefixes the server's and the client's command lines get.
  virtual std::vector<std::string> ServerPrefix() const = 0;
  virtual std::vector<std::string> ClientPrefix() const = 0;
  // What the server is told to listen on (HOST:PORT).
  virtual std::string ServerListenAddress() const = 0;
  // Given the address the server printed, the address the client connects to.
  virtual StatusOr<std::string> Attach(const std::string& server_address) = 0;
  // Trace time 0 (steps are applied from now on).
  virtual void StartClock() = 0;
  // Tears everything down; idempotent.
  virtual void Stop() = 0;
  // One line for progress output.
  virtual std::string Describe() const = 0;
};

// Unavailable (naming why: not root, no ip/tc, a command failed) when the
// namespaces cannot be made; nothing is left behind then. Commands' output
// goes to log_dir/netns-*.{out,err}.
StatusOr<std::unique_ptr<ShapedLink>> MakeNetnsLink(const BandwidthTrace& trace, const std::string& log_dir);
StatusOr<std::unique_ptr<ShapedLink>> MakeRelayLink(const BandwidthTrace& trace);

// tc tbf parameters for a rate: "rate Nkbit burst Bb latency 50ms" as argv.
std::vector<std::string> TbfArgs(double mbit);

// Network-namespace names this process would use (exposed for tests).
std::string NetnsPrefix();  // "lfes-<pid>-"

// The relay itself: listens on 127.0.0.1:0, connects each accepted client to
// `upstream` (HOST:PORT) and forwards both ways, each direction paced as one
// link of the trace's rate shared by all connections.
class PacedRelay {
 public:
  PacedRelay() = default;
  ~PacedRelay() { Stop(); }
  PacedRelay(const PacedRelay&) = delete;
  PacedRelay& operator=(const PacedRelay&) = delete;
  Status Start(const std::string& upstream, const BandwidthTrace& trace);
  void StartClock();
  void Stop();
  const std::string& address() const { return address_; }
  uint64_t bytes_down() const { return bytes_down_.load(); }  // upstream -> client
  uint64_t bytes_up() const { return bytes_up_.load(); }

 private:
  struct Pacer {
    std::mutex mu;
    std::chrono::steady_clock::time_point next_free{};
  };
  void AcceptLoop();
  void Pump(int from, int to, Pacer* pacer, std::atomic<uint64_t>* counter);
  double ElapsedMs() const;

  BandwidthTrace trace_ = BandwidthTrace::Constant(1);
  std::string upstream_host_;
  int upstream_port_ = 0;
  int listen_fd_ = -1;
  std::string address_;
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> clock_start_ns_{0};
  Pacer down_, up_;
  std::atomic<uint64_t> bytes_down_{0}, bytes_up_{0};
  std::thread accept_thread_;
  std::mutex threads_mu_;
  std::vector<std::thread> pumps_;
  std::vector<int> fds_;
};

}  // namespace lf::tool
