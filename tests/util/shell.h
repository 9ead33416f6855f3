// Runs a command line through the shell for the tests of the command-line tools
// and returns its exit code with stdout and stderr together. POSIX only.
// (tests/tools/tool_process.h runs an argv without a shell, with the two
// streams apart.)
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace lf::testing {

struct ShellRun {
  int rc = -1;      // the exit status; -1 when the shell could not run or was killed
  std::string out;  // stdout and stderr, interleaved as written
};

inline ShellRun RunShell(const std::string& cmd) {
  ShellRun r;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (p == nullptr) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
  int st = ::pclose(p);
  r.rc = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

}  // namespace lf::testing
