#include "client/lfload/server_probe.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "common/util/flags.h"
#include "common/util/text.h"

namespace lf::load {
namespace {

constexpr size_t kMaxBody = 8u << 20;

bool IsNameChar(char c, bool first) {
  return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_' || c == ':' || (!first && c >= '0' && c <= '9');
}

// Prometheus values: a float, or +Inf / -Inf / NaN.
bool ParseValue(const std::string& s, double* v) {
  if (s == "+Inf" || s == "Inf") {
    *v = INFINITY;
    return true;
  }
  if (s == "-Inf") {
    *v = -INFINITY;
    return true;
  }
  if (s == "NaN") {
    *v = NAN;
    return true;
  }
  return ParseDouble(s, v);
}

struct Fd {
  int fd = -1;
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

double NowSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

StatusOr<MetricMap> ParsePrometheusText(const std::string& text) {
  MetricMap out;
  LF_RETURN_IF_ERROR(ForEachContentLine(text, [&](int n, const std::string& l) -> Status {
    auto bad = [&](const std::string& why) {
      return Status::Corruption("metrics line " + std::to_string(n) + ": " + why + ": '" + l.substr(0, 120) + "'");
    };
    size_t i = 0;
    if (!IsNameChar(l[0], true)) return bad("metric name expected");
    while (i < l.size() && IsNameChar(l[i], i == 0)) ++i;
    size_t name_end = i;
    if (i < l.size() && l[i] == '{') {
      bool in_quotes = false;
      for (++i; i < l.size(); ++i) {
        if (in_quotes) {
          if (l[i] == '\\') ++i;
          else if (l[i] == '"') in_quotes = false;
        } else if (l[i] == '"') {
          in_quotes = true;
        } else if (l[i] == '}') {
          break;
        }
      }
      if (i >= l.size()) return bad("unterminated label set");
      ++i;
      name_end = i;
    }
    if (i >= l.size() || (l[i] != ' ' && l[i] != '\t')) return bad("value expected after the name");
    std::string key = l.substr(0, name_end);
    std::istringstream rest(l.substr(i));
    std::string value_text, ts, extra;
    rest >> value_text >> ts >> extra;
    if (!extra.empty()) return bad("too many fields");
    if (!ts.empty()) {
      int64_t t;
      if (!ParseInt64(ts, &t)) return bad("bad timestamp");
    }
    double v;
    if (!ParseValue(value_text, &v)) return bad("bad value");
    out[key] = v;
    return Status::Ok();
  }));
  return out;
}

StatusOr<HttpUrl> ParseHttpUrl(const std::string& url) {
  const std::string scheme = "http://";
  if (url.rfind(scheme, 0) != 0) {
    return Status::InvalidArgument("metrics URL '" + url + "' must start with http:// (https is not supported)");
  }
  std::string rest = url.substr(scheme.size());
  size_t slash = rest.find('/');
  std::string hostport = slash == std::string::npos ? rest : rest.substr(0, slash);
  HttpUrl u;
  u.path = slash == std::string::npos ? "/metrics" : rest.substr(slash);
  std::string port_text;
  if (!hostport.empty() && hostport[0] == '[') {
    size_t close = hostport.find(']');
    if (close == std::string::npos) return Status::InvalidArgument("metrics URL '" + url + "': unterminated [");
    u.host = hostport.substr(1, close - 1);
    if (close + 1 < hostport.size()) {
      if (hostport[close + 1] != ':') return Status::InvalidArgument("metrics URL '" + url + "': bad port");
      port_text = hostport.substr(close + 2);
    }
  } else {
    size_t colon = hostport.rfind(':');
    u.host = hostport.substr(0, colon);
    if (colon != std::string::npos) port_text = hostport.substr(colon + 1);
  }
  if (u.host.empty()) return Status::InvalidArgument("metrics URL '" + url + "' has no host");
  if (!port_text.empty()) {
    int64_t p;
    if (!ParseInt64(port_text, &p) || p < 1 || p > 65535) {
      return Status::InvalidArgument("metrics URL '" + url + "': port must be 1..65535");
    }
    u.port = static_cast<uint16_t>(p);
  }
  for (char c : u.path) {
    if (static_cast<unsigned char>(c) <= ' ' || c == 0x7f) {
      return Status::InvalidArgument("metrics URL '" + url + "': path holds a space or control character");
    }
  }
  return u;
}

bool IsLoopbackHost(const std::string& host) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  if (::getaddrinfo(host.c_str(), nullptr, &hints, &res) != 0) return false;
  bool all = res != nullptr;
  for (addrinfo* a = res; a; a = a->ai_next) {
    if (a->ai_family == AF_INET) {
      auto* in = reinterpret_cast<sockaddr_in*>(a->ai_addr);
      all = all && (ntohl(in->sin_addr.s_addr) >> 24) == 127;
    } else if (a->ai_family == AF_INET6) {
      auto* in6 = reinterpret_cast<sockaddr_in6*>(a->ai_addr);
      all = all && IN6_IS_ADDR_LOOPBACK(&in6->sin6_addr);
    } else {
      all = false;
    }
  }
  ::freeaddrinfo(res);
  return all;
}

StatusOr<std::string> ParseHttpResponse(const std::string& response) {
  size_t eol = response.find("\r\n");
  if (eol == std::string::npos) return Status::Corruption("HTTP response without a status line");
  std::string status_line = response.substr(0, eol);
  if (status_line.rfind("HTTP/1.", 0) != 0 || status_line.size() < 12) {
    return Status::Corruption("not an HTTP/1.x status line: '" + status_line.substr(0, 80) + "'");
  }
  std::string code = status_line.substr(9, 3);
  if (code != "200") return Status::Unavailable("metrics endpoint answered '" + status_line.substr(9, 80) + "'");
  size_t body = response.find("\r\n\r\n");
  if (body == std::string::npos) return Status::Corruption("HTTP response headers never end");
  return response.substr(body + 4);
}

StatusOr<std::string> HttpGet(const HttpUrl& url, int timeout_ms) {
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  std::string where = url.host + ":" + std::to_string(url.port);
  if (int rc = ::getaddrinfo(url.host.c_str(), std::to_string(url.port).c_str(), &hints, &res); rc != 0) {
    return Status::Unavailable("metrics " + where + ": " + gai_strerror(rc));
  }
  Fd s;
  std::string last_error = "no address";
  auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  auto remaining = [&] {
    return std::max<int>(0, static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                                 deadline - std::chrono::steady_clock::now())
                                                 .count()));
  };
  for (addrinfo* a = res; a; a = a->ai_next) {
    s.fd = ::socket(a->ai_family, a->ai_socktype | SOCK_NONBLOCK | SOCK_CLOEXEC, a->ai_protocol);
    if (s.fd < 0) {
      last_error = std::strerror(errno);
      continue;
    }
    int rc = ::connect(s.fd, a->ai_addr, a->ai_addrlen);
    if (rc < 0 && errno == EINPROGRESS) {
      pollfd p{s.fd, POLLOUT, 0};
      if (::poll(&p, 1, remaining()) == 1) {
        int err = 0;
        socklen_t len = sizeof(err);
        ::getsockopt(s.fd, SOL_SOCKET, SO_ERROR, &err, &len);
        rc = err == 0 ? 0 : -1;
        errno = err;
      } else {
        errno = ETIMEDOUT;
      }
    }
    if (rc == 0) break;
    last_error = std::strerror(errno);
    ::close(s.fd);
    s.fd = -1;
  }
  ::freeaddrinfo(res);
  if (s.fd < 0) return Status::Unavailable("metrics " + where + ": " + last_error);
  std::string req = "GET " + url.path + " HTTP/1.0\r\nHost: " + url.host + "\r\nConnection: close\r\n\r\n";
  size_t sent = 0;
  while (sent < req.size()) {
    pollfd p{s.fd, POLLOUT, 0};
    if (::poll(&p, 1, remaining()) != 1) return Status::Unavailable("metrics " + where + ": write timed out");
    ssize_t n = ::send(s.fd, req.data() + sent, req.size() - sent, MSG_NOSIGNAL);
    if (n < 0 && errno != EAGAIN && errno != EINTR) return Status::Unavailable("metrics " + where + ": " + std::strerror(errno));
    if (n > 0) sent += static_cast<size_t>(n);
  }
  std::string resp;
  char buf[16384];
  for (;;) {
    pollfd p{s.fd, POLLIN, 0};
    if (::poll(&p, 1, remaining()) != 1) return Status::Unavailable("metrics " + where + ": read timed out");
    ssize_t n = ::recv(s.fd, buf, sizeof(buf), 0);
    if (n == 0) break;
    if (n < 0) {
      if (errno == EAGAIN || errno == EINTR) continue;
      return Status::Unavailable("metrics " + where + ": " + std::strerror(errno));
    }
    resp.append(buf, static_cast<size_t>(n));
    if (resp.size() > kMaxBody) return Status::ResourceExhausted("metrics " + where + ": response over 8 MiB");
  }
  auto body = ParseHttpResponse(resp);
  if (!body.ok()) return body.status().WithContext("metrics " + where);
  return body;
}

StatusOr<ProcStat> ParseProcStat(const std::string& stat, const std::string& status, long clock_ticks) {
  ProcStat p;
  size_t close = stat.rfind(')');
  if (close == std::string::npos) return Status::Corruption("/proc stat: no ')' after the command name");
  std::istringstream in(stat.substr(close + 1));
  std::vector<std::string> f;
  std::string w;
  while (in >> w) f.push_back(w);
  // After the name: state(3) ... utime(14) stime(15): indices 11 and 12 here.
  if (f.size() < 13) return Status::Corruption("/proc stat: only " + std::to_string(f.size()) + " fields after the name");
  int64_t ut, st;
  if (!ParseInt64(f[11], &ut) || !ParseInt64(f[12], &st) || ut < 0 || st < 0) {
    return Status::Corruption("/proc stat: utime/stime are not counts");
  }
  p.cpu_seconds = static_cast<double>(ut + st) / static_cast<double>(clock_ticks > 0 ? clock_ticks : 100);
  std::istringstream sin(status);
  std::string line;
  bool rss = false;
  while (std::getline(sin, line)) {
    auto kb = [&](const char* key, uint64_t* out) {
      size_t k = std::strlen(key);
      if (line.compare(0, k, key) != 0) return false;
      std::istringstream v(line.substr(k));
      int64_t n;
      std::string num;
      v >> num;
      if (!ParseInt64(num, &n) || n < 0) return false;
      *out = static_cast<uint64_t>(n) * 1024;
      return true;
    };
    if (kb("VmRSS:", &p.rss_bytes)) rss = true;
    kb("VmHWM:", &p.hwm_bytes);
  }
  if (!rss) return Status::Corruption("/proc status: no VmRSS line");
  return p;
}

StatusOr<ProcStat> ReadProcStat(int pid) {
  auto slurp = [](const std::string& path, std::string* out) {
    std::ifstream f(path);
    if (!f) return false;
    std::ostringstream ss;
    ss << f.rdbuf();
    *out = ss.str();
    return true;
  };
  std::string stat, status;
  std::string base = "/proc/" + std::to_string(pid);
  if (!slurp(base + "/stat", &stat) || !slurp(base + "/status", &status)) {
    return Status::NotFound("server pid " + std::to_string(pid) + ": no such process (cannot read " + base + ")");
  }
  auto r = ParseProcStat(stat, status, ::sysconf(_SC_CLK_TCK));
  if (!r.ok()) return r.status().WithContext(base);
  return r;
}

ServerProbe::ServerProbe(std::string metrics_url, int server_pid, int interval_ms)
    : url_text_(std::move(metrics_url)), pid_(server_pid), interval_ms_(std::max(10, interval_ms)) {}

ServerProbe::~ServerProbe() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

StatusOr<ServerSample> ServerProbe::Take() {
  ServerSample s;
  s.t = NowSeconds() - t0_;
  if (!url_text_.empty()) {
    LF_ASSIGN_OR_RETURN(std::string body, HttpGet(url_, 2000));
    auto m = ParsePrometheusText(body);
    if (!m.ok()) return m.status().WithContext("metrics " + url_text_);
    s.metrics = std::move(m).value();
    s.has_metrics = true;
    auto cpu = s.metrics.find("process_cpu_seconds_total");
    auto rss = s.metrics.find("process_resident_memory_bytes");
    if (cpu != s.metrics.end() && rss != s.metrics.end()) {
      s.has_proc = true;
      s.cpu_seconds = cpu->second;
      s.rss_bytes = rss->second;
    }
  }
  if (pid_ > 0) {  // /proc wins: it is read at the same instant
    LF_ASSIGN_OR_RETURN(ProcStat p, ReadProcStat(pid_));
    s.has_proc = true;
    s.cpu_seconds = p.cpu_seconds;
    s.rss_bytes = static_cast<double>(p.rss_bytes);
  }
  return s;
}

Status ServerProbe::Begin() {
  t0_ = NowSeconds();
  if (!url_text_.empty()) {
    LF_ASSIGN_OR_RETURN(url_, ParseHttpUrl(url_text_));
  }
  LF_ASSIGN_OR_RETURN(before_, Take());
  return Status::Ok();
}

void ServerProbe::StartSampling() {
  if (!enabled()) return;
  thread_ = std::thread([this] {
    while (!stop_.load()) {
      auto next = std::chrono::steady_clock::now() + std::chrono::milliseconds(interval_ms_);
      auto s = Take();
      if (s.ok()) {
        std::lock_guard<std::mutex> l(mu_);
        samples_.push_back(std::move(s).value());
      }
      while (!stop_.load() && std::chrono::steady_clock::now() < next) {
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
    }
  });
}

Status ServerProbe::End() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  LF_ASSIGN_OR_RETURN(after_, Take());
  return Status::Ok();
}

std::vector<ServerSample> ServerProbe::samples() const {
  std::lock_guard<std::mutex> l(mu_);
  return samples_;
}

}  // namespace lf::load
