#include "common/util/host_port.h"

#include "common/util/flags.h"

namespace lf {

Status SplitHostPort(const std::string& a, std::string* host, uint16_t* port) {
  size_t colon;
  if (!a.empty() && a[0] == '[') {
    size_t close = a.find(']');
    if (close == std::string::npos || close == 1 || close + 1 >= a.size() || a[close + 1] != ':') {
      return Status::InvalidArgument("address '" + a + "' is not [host]:port");
    }
    *host = a.substr(1, close - 1);
    colon = close + 1;
  } else {
    colon = a.rfind(':');
    if (colon == std::string::npos || colon == 0) return Status::InvalidArgument("address '" + a + "' is not host:port");
    *host = a.substr(0, colon);
  }
  int64_t p;
  if (!ParseInt64(a.substr(colon + 1), &p) || p < 0 || p > 65535) {
    return Status::InvalidArgument("address '" + a + "' has no valid port (0-65535)");
  }
  *port = static_cast<uint16_t>(p);
  return Status::Ok();
}

}  // namespace lf
