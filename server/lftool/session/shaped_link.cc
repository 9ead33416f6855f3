#include "server/lftool/session/shaped_link.h"

#include <arpa/inet.h>
#include <dirent.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <condition_variable>
#include <cstring>

#include "common/util/host_port.h"
#include "server/lftool/session/subprocess.h"

namespace lf::tool {
namespace {

using Clock = std::chrono::steady_clock;

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(Clock::now().time_since_epoch()).count();
}

// ---- netns + tc tbf ------------------------------------------------------------

std::atomic<int> g_link_seq{0};

class NetnsLink final : public ShapedLink {
 public:
  NetnsLink(BandwidthTrace trace, std::string log_dir, std::string ip, std::string tc)
      : trace_(std::move(trace)), log_dir_(std::move(log_dir)), ip_(std::move(ip)), tc_(std::move(tc)) {}
  ~NetnsLink() override { Stop(); }

  Status Setup() {
    int seq = g_link_seq.fetch_add(1);
    pid_t pid = ::getpid();
    ns_s_ = NetnsPrefix() + std::to_string(seq) + "-s";
    ns_c_ = NetnsPrefix() + std::to_string(seq) + "-c";
    char v[16];
    std::snprintf(v, sizeof v, "lfes%x%xs", static_cast<unsigned>(pid) & 0x3fffff, seq & 0xf);
    veth_s_ = v;
    veth_c_ = veth_s_;
    veth_c_.back() = 'c';
    uint32_t id = ((static_cast<uint32_t>(pid) << 4) | (static_cast<uint32_t>(seq) & 0xf)) & 0x3fffff;
    uint32_t base = (10u << 24) | (id << 2);
    addr_s_ = Ip(base + 1);
    addr_c_ = Ip(base + 2);
    SweepStale();
    LF_RETURN_IF_ERROR(Cmd({ip_, "netns", "add", ns_s_}, "add-s"));
    cleanup::AddNetns(ns_s_, ip_);
    made_ = true;
    LF_RETURN_IF_ERROR(Cmd({ip_, "netns", "add", ns_c_}, "add-c"));
    cleanup::AddNetns(ns_c_, ip_);
    LF_RETURN_IF_ERROR(
        Cmd({ip_, "-n", ns_s_, "link", "add", veth_s_, "type", "veth", "peer", "name", veth_c_, "netns", ns_c_},
            "veth"));
    for (const auto& [ns, dev, addr] : {std::tuple{ns_s_, veth_s_, addr_s_}, std::tuple{ns_c_, veth_c_, addr_c_}}) {
      LF_RETURN_IF_ERROR(Cmd({ip_, "-n", ns, "addr", "add", addr + "/30", "dev", dev}, "addr"));
      LF_RETURN_IF_ERROR(Cmd({ip_, "-n", ns, "link", "set", dev, "up"}, "up"));
      LF_RETURN_IF_ERROR(Cmd({ip_, "-n", ns, "link", "set", "lo", "up"}, "lo"));
      LF_RETURN_IF_ERROR(Tc(ns, dev, "add", trace_.steps().front().mbit));
    }
    return Status::Ok();
  }

  std::string kind() const override { return "netns-tbf"; }
  std::vector<std::string> ServerPrefix() const override { return {ip_, "netns", "exec", ns_s_}; }
  std::vector<std::string> ClientPrefix() const override { return {ip_, "netns", "exec", ns_c_}; }
  std::string ServerListenAddress() const override { return addr_s_ + ":7878"; }
  StatusOr<std::string> Attach(const std::string& server_address) override { return server_address; }
  std::string Describe() const override {
    return "netns " + ns_s_ + " (" + addr_s_ + ") <-veth-> " + ns_c_ + " (" + addr_c_ + "), tc tbf " +
           trace_.Describe() + " Mbit/s both directions";
  }

  void StartClock() override {
    if (trace_.steps().size() < 2 || updater_.joinable()) return;
    auto start = Clock::now();
    updater_ = std::thread([this, start] {
      for (size_t i = 1; i < trace_.steps().size(); ++i) {
        const BandwidthStep& s = trace_.steps()[i];
        std::unique_lock<std::mutex> l(mu_);
        if (cv_.wait_until(l, start + std::chrono::duration<double, std::milli>(s.t_ms), [this] { return stopping_; }))
          return;
        l.unlock();
        // Server->client first: that is the direction that matters.
        (void)Tc(ns_s_, veth_s_, "change", s.mbit);
        (void)Tc(ns_c_, veth_c_, "change", s.mbit);
      }
    });
  }

  void Stop() override {
    {
      std::lock_guard<std::mutex> l(mu_);
      stopping_ = true;
    }
    cv_.notify_all();
    if (updater_.joinable()) updater_.join();
    if (!made_) return;
    made_ = false;
    for (const std::string& ns : {ns_c_, ns_s_}) {
      (void)Cmd({ip_, "netns", "del", ns}, "del");
      cleanup::RemoveNetns(ns);
    }
  }

 private:
  static std::string Ip(uint32_t a) {
    char b[20];
    std::snprintf(b, sizeof b, "%u.%u.%u.%u", a >> 24, (a >> 16) & 255, (a >> 8) & 255, a & 255);
    return b;
  }

  Status Cmd(const std::vector<std::string>& argv, const std::string& tag) {
    LF_ASSIGN_OR_RETURN(ProcResult r, RunProcess(argv, log_dir_, "netns-" + tag, 20));
    if (r.exit_code != 0) {
      std::string cmd;
      for (const auto& a : argv) cmd += (cmd.empty() ? "" : " ") + a;
      std::string e = r.err.substr(0, 300);
      while (!e.empty() && e.back() == '\n') e.pop_back();
      return Status::Unavailable("'" + cmd + "' failed (exit " + std::to_string(r.exit_code) + "): " + e);
    }
    return Status::Ok();
  }

  Status Tc(const std::string& ns, const std::string& dev, const std::string& verb, double mbit) {
    std::vector<std::string> a = {ip_, "netns", "exec", ns, tc_, "qdisc", verb, "dev", dev, "root", "tbf"};
    for (auto& x : TbfArgs(mbit)) a.push_back(x);
    return Cmd(a, "tc");
  }

  // Namespaces named by a previous run whose process is gone.
  void SweepStale() {
    DIR* d = ::opendir("/run/netns");
    if (!d) return;
    std::vector<std::string> stale;
    while (dirent* e = ::readdir(d)) {
      std::string n = e->d_name;
      if (n.rfind("lfes-", 0) != 0) continue;
      long pid = std::atol(n.c_str() + 5);
      if (pid > 0 && pid != ::getpid() && ::kill(static_cast<pid_t>(pid), 0) != 0 && errno == ESRCH) stale.push_back(n);
    }
    ::closedir(d);
    for (const auto& n : stale) (void)Cmd({ip_, "netns", "del", n}, "sweep");
  }

  BandwidthTrace trace_;
  std::string log_dir_, ip_, tc_;
  std::string ns_s_, ns_c_, veth_s_, veth_c_, addr_s_, addr_c_;
  bool made_ = false;
  std::thread updater_;
  std::mutex mu_;
  std::condition_variable cv_;
  bool stopping_ = false;
};

// ---- relay ---------------------------------------------------------------------

class RelayLink final : public ShapedLink {
 public:
  explicit RelayLink(BandwidthTrace trace) : trace_(std::move(trace)) {}
  ~RelayLink() override { Stop(); }
  std::string kind() const override { return "relay"; }
  std::vector<std::string> ServerPrefix() const override { return {}; }
  std::vector<std::string> ClientPrefix() const override { return {}; }
  std::string ServerListenAddress() const override { return "127.0.0.1:0"; }
  StatusOr<std::string> Attach(const std::string& server_address) override {
    LF_RETURN_IF_ERROR(relay_.Start(server_address, trace_));
    return relay_.address();
  }
  void StartClock() override { relay_.StartClock(); }
  void Stop() override { relay_.Stop(); }
  std::string Describe() const override {
    return "user-space relay on loopback " + (relay_.address().empty() ? std::string("127.0.0.1") : relay_.address()) +
           ", paced " + trace_.Describe() + " Mbit/s both directions";
  }

 private:
  BandwidthTrace trace_;
  PacedRelay relay_;
};

}  // namespace

std::string NetnsPrefix() { return "lfes-" + std::to_string(::getpid()) + "-"; }

std::vector<std::string> TbfArgs(double mbit) {
  long long kbit = std::max(8LL, std::llround(mbit * 1000));
  double bytes_per_s = kbit * 1000.0 / 8.0;
  // Burst: at least a few full-size packets, and 4 ms of the rate (timer
  // granularity) so high rates are reached.
  long long burst = std::max(16384LL, std::llround(bytes_per_s * 0.004));
  return {"rate", std::to_string(kbit) + "kbit", "burst", std::to_string(burst) + "b", "latency", "50ms"};
}

StatusOr<std::unique_ptr<ShapedLink>> MakeNetnsLink(const BandwidthTrace& trace, const std::string& log_dir) {
  if (::geteuid() != 0) return Status::Unavailable("not running as root (network namespaces need root)");
  std::string ip = FirstExecutable({"/usr/sbin/ip", "/sbin/ip", "/usr/bin/ip", "/bin/ip"});
  if (ip.empty()) return Status::Unavailable("ip(8) not found (iproute2)");
  std::string tc = FirstExecutable({"/usr/sbin/tc", "/sbin/tc", "/usr/bin/tc", "/bin/tc"});
  if (tc.empty()) return Status::Unavailable("tc(8) not found (iproute2)");
  cleanup::InstallHandlers();
  auto link = std::make_unique<NetnsLink>(trace, log_dir, ip, tc);
  if (Status s = link->Setup(); !s.ok()) {
    link->Stop();
    return Status::Unavailable(s.message());
  }
  return std::unique_ptr<ShapedLink>(std::move(link));
}

StatusOr<std::unique_ptr<ShapedLink>> MakeRelayLink(const BandwidthTrace& trace) {
  return std::unique_ptr<ShapedLink>(std::make_unique<RelayLink>(trace));
}

// ---- PacedRelay ----------------------------------------------------------------

Status PacedRelay::Start(const std::string& upstream, const BandwidthTrace& trace) {
  Stop();
  stop_ = false;
  uint16_t port = 0;
  LF_RETURN_IF_ERROR(lf::SplitHostPort(upstream, &upstream_host_, &port));
  if (port == 0) return Status::InvalidArgument("address '" + upstream + "' has no port to connect to");
  upstream_port_ = port;
  trace_ = trace;
  listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (listen_fd_ < 0) return Status::IOError(std::string("relay socket: ") + std::strerror(errno));
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  a.sin_port = 0;
  socklen_t len = sizeof a;
  if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(listen_fd_, 16) != 0 ||
      ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
    Status s = Status::IOError(std::string("relay bind/listen: ") + std::strerror(errno));
    ::close(listen_fd_);
    listen_fd_ = -1;
    return s;
  }
  address_ = "127.0.0.1:" + std::to_string(ntohs(a.sin_port));
  clock_start_ns_ = NowNs();
  accept_thread_ = std::thread([this] { AcceptLoop(); });
  return Status::Ok();
}

void PacedRelay::StartClock() { clock_start_ns_ = NowNs(); }

double PacedRelay::ElapsedMs() const { return (NowNs() - clock_start_ns_.load()) / 1e6; }

void PacedRelay::Stop() {
  stop_ = true;
  if (accept_thread_.joinable()) accept_thread_.join();
  {
    std::lock_guard<std::mutex> l(threads_mu_);
    for (int fd : fds_) ::shutdown(fd, SHUT_RDWR);
  }
  for (auto& t : pumps_) t.join();
  pumps_.clear();
  for (int fd : fds_) ::close(fd);
  fds_.clear();
  if (listen_fd_ >= 0) ::close(listen_fd_);
  listen_fd_ = -1;
}

void PacedRelay::AcceptLoop() {
  while (!stop_) {
    pollfd p{listen_fd_, POLLIN, 0};
    if (::poll(&p, 1, 50) <= 0) continue;
    int c = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (c < 0) continue;
    int u = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    // Small buffers on the relay's sockets: what the link holds in flight stays
    // about what a shaped link's queue would, so the server's reordering (view
    // priority) acts on the bytes still to send.
    int buf = 64 * 1024, one = 1;
    ::setsockopt(u, SOL_SOCKET, SO_RCVBUF, &buf, sizeof buf);
    ::setsockopt(c, SOL_SOCKET, SO_SNDBUF, &buf, sizeof buf);
    ::setsockopt(u, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    ::setsockopt(c, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(upstream_port_));
    if (u < 0 || ::inet_pton(AF_INET, upstream_host_.c_str(), &a.sin_addr) != 1 ||
        ::connect(u, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      if (u >= 0) ::close(u);
      ::close(c);
      continue;
    }
    std::lock_guard<std::mutex> l(threads_mu_);
    fds_.push_back(c);
    fds_.push_back(u);
    pumps_.emplace_back([this, u, c] { Pump(u, c, &down_, &bytes_down_); });
    pumps_.emplace_back([this, c, u] { Pump(c, u, &up_, &bytes_up_); });
  }
}

void PacedRelay::Pump(int from, int to, Pacer* pacer, std::atomic<uint64_t>* counter) {
  std::vector<char> buf(16384);
  while (!stop_) {
    double bps = trace_.BytesPerSecondAt(ElapsedMs());
    // About 2 ms of the rate per write (at least one packet, at most 16 KiB).
    size_t chunk = std::clamp<size_t>(static_cast<size_t>(bps * 0.002), 1448, buf.size());
    pollfd p{from, POLLIN, 0};
    int pr = ::poll(&p, 1, 50);
    if (pr == 0) continue;
    if (pr < 0 && errno == EINTR) continue;
    ssize_t n = ::read(from, buf.data(), chunk);
    if (n <= 0) break;
    Clock::time_point when;
    {
      std::lock_guard<std::mutex> l(pacer->mu);
      auto now = Clock::now();
      // An idle link does not bank credit beyond one chunk.
      when = std::max(now, pacer->next_free);
      pacer->next_free = when + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(n / bps));
    }
    std::this_thread::sleep_until(when);
    ssize_t off = 0;
    while (off < n) {
      ssize_t w = ::send(to, buf.data() + off, static_cast<size_t>(n - off), MSG_NOSIGNAL);
      if (w < 0 && errno == EINTR) continue;
      if (w <= 0) {
        off = -1;
        break;
      }
      off += w;
    }
    if (off < 0) break;
    counter->fetch_add(static_cast<uint64_t>(n));
  }
  ::shutdown(from, SHUT_RDWR);
  ::shutdown(to, SHUT_RDWR);
}

}  // namespace lf::tool
