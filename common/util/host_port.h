// Network addresses as every tool and configuration file writes them:
// "host:port", or "[v6]:port" for an IPv6 literal (a bare "::1:7878" splits at
// its last colon). Errors quote the whole address.
#pragma once

#include <cstdint>
#include <string>

#include "common/util/status.h"

namespace lf {

// Splits `address` into `host` (brackets removed) and `port`. The host must
// not be empty; the port is decimal in 0..65535 (0 is allowed: "any free
// port" for a listener; a client that connects checks for >= 1 itself).
// InvalidArgument otherwise; *host and *port are then unspecified.
Status SplitHostPort(const std::string& address, std::string* host, uint16_t* port);

}  // namespace lf
