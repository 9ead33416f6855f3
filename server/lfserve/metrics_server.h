// The HTTP metrics endpoint (Boost.Beast): GET /metrics answers the
// Prometheus text format; GET /ready answers 200 "ready" once the catalog is
// loaded, 503 "loading" / "draining" (after SIGTERM) otherwise; anything else 404. One request per connection,
// requests over 8 KiB or slower than 5 s are dropped.
#pragma once

#include <memory>
#include <string>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>

#include "common/util/status.h"
#include "server/lfserve/metrics.h"

namespace lf::serve {

class MetricsServer {
 public:
  MetricsServer(boost::asio::io_context& ioc, const Metrics& metrics);
  ~MetricsServer();
  Status Listen(const std::string& host, uint16_t port);
  boost::asio::ip::tcp::endpoint local_endpoint() const;
  void Start();
  void Stop();

 private:
  struct Impl;
  std::shared_ptr<Impl> impl_;
};

}  // namespace lf::serve
