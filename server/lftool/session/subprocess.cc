#include "server/lftool/session/subprocess.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

namespace lf::tool {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

std::string ReadAll(const std::string& p) {
  std::ifstream f(p);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string Join(const std::vector<std::string>& v, const std::string& sep) {
  std::string o;
  for (size_t i = 0; i < v.size(); ++i) o += (i ? sep : "") + v[i];
  return o;
}

[[noreturn]] void ExecOrDie(const std::vector<std::string>& argv) {
  std::vector<char*> a;
  for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
  a.push_back(nullptr);
  ::execv(a[0], a.data());
  std::fprintf(stderr, "exec %s: %s\n", a[0], std::strerror(errno));
  ::_exit(127);
}

int ExitCode(int st) { return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + (WIFSIGNALED(st) ? WTERMSIG(st) : 0); }

}  // namespace

StatusOr<ProcResult> RunProcess(const std::vector<std::string>& argv, const std::string& log_dir,
                                const std::string& tag, double timeout_s) {
  if (argv.empty()) return Status::InvalidArgument("RunProcess: empty argv");
  std::string out_path = log_dir + "/" + tag + ".out", err_path = log_dir + "/" + tag + ".err";
  auto t0 = Clock::now();
  pid_t pid = ::fork();
  if (pid < 0) return Status::IOError(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    int o = ::open(out_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    int e = ::open(err_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (o < 0 || e < 0) ::_exit(126);
    ::dup2(o, 1);
    ::dup2(e, 2);
    int devnull = ::open("/dev/null", O_RDONLY);
    if (devnull >= 0) ::dup2(devnull, 0);
    ExecOrDie(argv);
  }
  cleanup::AddPid(pid);
  ProcResult r;
  int st = 0;
  for (;;) {
    pid_t w = ::waitpid(pid, &st, timeout_s > 0 ? WNOHANG : 0);
    if (w == pid) break;
    if (w < 0 && errno != EINTR) {
      cleanup::RemovePid(pid);
      return Status::IOError(std::string("waitpid: ") + std::strerror(errno));
    }
    if (timeout_s > 0 && w == 0) {
      if (std::chrono::duration<double>(Clock::now() - t0).count() > timeout_s && !r.timed_out) {
        r.timed_out = true;
        ::kill(pid, SIGKILL);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }
  cleanup::RemovePid(pid);
  r.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  r.exit_code = ExitCode(st);
  r.out = ReadAll(out_path);
  r.err = ReadAll(err_path);
  return r;
}

Status ServerProcess::Start(const std::vector<std::string>& argv, const std::string& stderr_path,
                            const std::string& marker, double timeout_s) {
  Stop();
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) return Status::IOError(std::string("pipe: ") + std::strerror(errno));
  pid_ = ::fork();
  if (pid_ < 0) return Status::IOError(std::string("fork: ") + std::strerror(errno));
  if (pid_ == 0) {
    ::dup2(fds[1], 1);
    int e = ::open(stderr_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    if (e >= 0) ::dup2(e, 2);
    ExecOrDie(argv);
  }
  cleanup::AddPid(pid_);
  ::close(fds[1]);
  std::string buf;
  auto deadline = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < deadline) {
    pollfd p{fds[0], POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    char c[256];
    ssize_t n = ::read(fds[0], c, sizeof c);
    if (n <= 0) break;
    buf.append(c, static_cast<size_t>(n));
    size_t at = buf.find(marker);
    if (at != std::string::npos && buf.find('\n', at) != std::string::npos) {
      size_t from = at + marker.size();
      address_ = buf.substr(from, buf.find('\n', at) - from);
      ::close(fds[0]);  // the server's later stdout writes get EPIPE: servers here log to stderr
      return Status::Ok();
    }
  }
  ::close(fds[0]);
  Stop();
  std::string err = ReadAll(stderr_path).substr(0, 600);
  while (!err.empty() && err.back() == '\n') err.pop_back();
  return Status::Unavailable(fs::path(argv[0]).filename().string() + " did not print '" + marker + "' (log " +
                             stderr_path + (err.empty() ? ")" : "): " + err));
}

void ServerProcess::Stop() {
  if (pid_ <= 0) return;
  ::kill(pid_, SIGTERM);
  int st;
  bool gone = false;
  for (int i = 0; i < 100 && !gone; ++i) {
    if (::waitpid(pid_, &st, WNOHANG) == pid_) gone = true;
    else std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (!gone) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &st, 0);
  }
  cleanup::RemovePid(pid_);
  pid_ = -1;
}

std::string SelfDir() {
  std::error_code ec;
  fs::path p = fs::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

bool IsExecutable(const std::string& p) {
  std::error_code ec;
  return ::access(p.c_str(), X_OK) == 0 && !fs::is_directory(p, ec);
}

StatusOr<std::string> FindBinary(const std::string& given, const std::string& flag_name,
                                 const std::vector<std::string>& relative) {
  if (!given.empty()) {
    if (!IsExecutable(given)) return Status::NotFound("--" + flag_name + " " + given + ": not an executable file");
    return given;
  }
  std::string self = SelfDir();
  std::vector<std::string> tried;
  for (const std::string& r : relative) {
    std::string p = (fs::path(self) / r).lexically_normal().string();
    if (IsExecutable(p)) return p;
    tried.push_back(p);
  }
  return Status::NotFound(flag_name + " not found (looked at " + Join(tried, ", ") + "); pass --" + flag_name +
                          " PATH");
}

void AddProductBinaryFlag(Flags* f, const std::string& name, std::string* path) {
  f->Add("--" + name, path, name + " binary (default: next to lftool in the build tree)");
}

StatusOr<std::string> FindProductBinary(const std::string& given, const std::string& name) {
  // Relative to lftool's directory: the build tree (build/server/lftool), then
  // one directory for every binary (an install).
  static const std::map<std::string, std::vector<std::string>> kRelative = {
      {"lfbuild", {"lfbuild", "../lfbuild"}},
      {"lfserve", {"lfserve/lfserve", "lfserve", "../lfserve/lfserve"}},
      {"lfview", {"../client/lfview/lfview", "lfview", "../../client/lfview/lfview"}},
      {"lfload", {"../client/lfload/lfload", "lfload", "../lfload/lfload"}},
  };
  auto it = kRelative.find(name);
  if (it == kRelative.end()) return Status::Internal("not a product binary: " + name);
  return FindBinary(given, name, it->second);
}

std::string EvalPlotScript(const std::string& name) {
  // This file is server/lftool/session/subprocess.cc: the repository root is
  // four up. A relative __FILE__ is relative to where it was compiled, the build
  // tree's server/ directory, which is where lftool itself is.
  fs::path file(__FILE__);
  if (file.is_relative()) file = fs::path(SelfDir()) / file;
  fs::path src = file.lexically_normal().parent_path().parent_path().parent_path().parent_path();
  return (src / "tools" / "eval" / "plots" / name).string();
}

std::string FirstExecutable(const std::vector<std::string>& candidates) {
  for (const auto& c : candidates)
    if (IsExecutable(c)) return c;
  return "";
}

// ---- Cleanup registry ---------------------------------------------------------

namespace cleanup {
namespace {

constexpr int kMaxPids = 32, kMaxNetns = 8, kNameMax = 64, kPathMax = 256;
std::atomic<pid_t> g_pids[kMaxPids];
struct NetnsSlot {
  std::atomic<bool> used{false};
  char name[kNameMax];
  char ip[kPathMax];
};
NetnsSlot g_netns[kMaxNetns];
std::mutex g_mu;  // registration only; never taken by the handler
std::atomic<bool> g_installed{false};

void DeleteNetnsSignalSafe(const char* ip, const char* name) {
  pid_t p = ::fork();
  if (p == 0) {
    int devnull = ::open("/dev/null", O_WRONLY);
    if (devnull >= 0) {
      ::dup2(devnull, 1);
      ::dup2(devnull, 2);
    }
    const char* argv[] = {ip, "netns", "del", name, nullptr};
    ::execv(ip, const_cast<char**>(argv));
    ::_exit(127);
  }
  if (p > 0) {
    int st;
    while (::waitpid(p, &st, 0) < 0 && errno == EINTR) {
    }
  }
}

void RunAllSignalSafe() {
  for (auto& slot : g_pids) {
    pid_t p = slot.exchange(0);
    if (p > 0) {
      ::kill(p, SIGKILL);
      int st;
      ::waitpid(p, &st, 0);
    }
  }
  for (auto& ns : g_netns) {
    if (ns.used.exchange(false)) DeleteNetnsSignalSafe(ns.ip, ns.name);
  }
}

void Handler(int sig) {
  RunAllSignalSafe();
  ::signal(sig, SIG_DFL);
  ::raise(sig);
}

}  // namespace

void InstallHandlers() {
  if (g_installed.exchange(true)) return;
  struct sigaction sa {};
  sa.sa_handler = Handler;
  sigemptyset(&sa.sa_mask);
  for (int s : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(s, &sa, nullptr);
  std::atexit([] { RunAllSignalSafe(); });
}

void AddPid(pid_t pid) {
  std::lock_guard<std::mutex> l(g_mu);
  for (auto& slot : g_pids) {
    pid_t expected = 0;
    if (slot.compare_exchange_strong(expected, pid)) return;
  }
}

void RemovePid(pid_t pid) {
  std::lock_guard<std::mutex> l(g_mu);
  for (auto& slot : g_pids) {
    pid_t expected = pid;
    if (slot.compare_exchange_strong(expected, 0)) return;
  }
}

bool AddNetns(const std::string& name, const std::string& ip_bin) {
  if (name.size() >= kNameMax || ip_bin.size() >= kPathMax) return false;
  std::lock_guard<std::mutex> l(g_mu);
  for (auto& ns : g_netns) {
    if (ns.used.load()) continue;
    std::memcpy(ns.name, name.c_str(), name.size() + 1);
    std::memcpy(ns.ip, ip_bin.c_str(), ip_bin.size() + 1);
    ns.used.store(true);
    return true;
  }
  return false;
}

void RemoveNetns(const std::string& name) {
  std::lock_guard<std::mutex> l(g_mu);
  for (auto& ns : g_netns) {
    if (ns.used.load() && name == ns.name) ns.used.store(false);
  }
}

void RunAll() { RunAllSignalSafe(); }

}  // namespace cleanup
}  // namespace lf::tool
