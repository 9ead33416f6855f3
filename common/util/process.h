// Process-wide resource settings shared by the servers and load tools.
#pragma once

#include <algorithm>
#include <sys/resource.h>

namespace lf {

// Raises the soft RLIMIT_NOFILE to the hard limit (a server with thousands of
// sessions needs one descriptor each); returns the soft limit now in effect.
inline int RaiseFdLimit() {
  rlimit r{};
  if (::getrlimit(RLIMIT_NOFILE, &r) != 0) return 0;
  if (r.rlim_cur < r.rlim_max) {
    rlimit want = r;
    want.rlim_cur = r.rlim_max;
    if (::setrlimit(RLIMIT_NOFILE, &want) == 0) r = want;
  }
  return r.rlim_cur == RLIM_INFINITY ? 1 << 30 : static_cast<int>(std::min<rlim_t>(r.rlim_cur, 1 << 30));
}

}  // namespace lf
