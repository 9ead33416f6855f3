// Subprocesses for the lftool commands that drive the product's binaries
// (eval-session): run to completion with captured output, start a server and
// read the address it prints, find a binary next to this lftool, and a
// process-wide cleanup registry so children and network namespaces are removed
// on exit, on error and on SIGINT / SIGTERM / SIGHUP.
#pragma once

#include <sys/types.h>

#include <string>
#include <vector>

#include "common/util/flags.h"
#include "common/util/status.h"

namespace lf::tool {

struct ProcResult {
  int exit_code = -1;  // 128 + signal when killed
  std::string out, err;
  double seconds = 0;
  bool timed_out = false;
};

// Runs argv (argv[0] a path) to completion; stdout and stderr go to
// log_dir/tag.out and .err and are returned. timeout_s > 0: SIGKILL after
// that long (timed_out set). The child is registered for cleanup while it runs.
StatusOr<ProcResult> RunProcess(const std::vector<std::string>& argv, const std::string& log_dir,
                                const std::string& tag, double timeout_s = 0);

// A long-running child (a server) whose stdout is scanned for a line starting
// with `marker` ("listening on "); the rest of that line is address().
// Stopped (SIGTERM, then SIGKILL after 2 s) by Stop() or the destructor.
class ServerProcess {
 public:
  ServerProcess() = default;
  ~ServerProcess() { Stop(); }
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;
  Status Start(const std::vector<std::string>& argv, const std::string& stderr_path, const std::string& marker,
               double timeout_s = 30);
  void Stop();
  const std::string& address() const { return address_; }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  std::string address_;
};

// The directory of the running executable.
std::string SelfDir();
bool IsExecutable(const std::string& path);
// `given` if set (must be executable), else the first executable of SelfDir()/r
// for r in `relative`; NotFound naming every place looked at.
StatusOr<std::string> FindBinary(const std::string& given, const std::string& flag_name,
                                 const std::vector<std::string>& relative);
// One of the product's binaries (lfbuild, lfserve, lfview, lfload) for a
// command that runs it: --NAME PATH if given, else where the build tree or an
// install puts it relative to lftool (FindBinary).
void AddProductBinaryFlag(Flags* f, const std::string& name, std::string* path);
StatusOr<std::string> FindProductBinary(const std::string& given, const std::string& name);
// tools/eval/plots/<name> of the source tree this lftool was built from.
std::string EvalPlotScript(const std::string& name);
// The first of `candidates` that is executable, or "".
std::string FirstExecutable(const std::vector<std::string>& candidates);

// Process-wide cleanup: registered child pids are killed (SIGKILL) and
// registered network namespaces deleted (`ip netns del`) when a handled signal
// arrives (SIGINT, SIGTERM, SIGHUP; the signal is then re-raised) and at
// normal exit. Registration is async-signal-safe to consume: fixed arrays.
namespace cleanup {
void InstallHandlers();  // idempotent
void AddPid(pid_t pid);
void RemovePid(pid_t pid);
// `ip_bin` is the path of ip(8). Names longer than 63 bytes are refused (false).
bool AddNetns(const std::string& name, const std::string& ip_bin);
void RemoveNetns(const std::string& name);
// Kills registered pids and deletes registered namespaces now (also what the
// signal handler and exit do).
void RunAll();
}  // namespace cleanup

}  // namespace lf::tool
