#include "server/lfserve/metrics_server.h"

#include <atomic>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>

#include "common/util/log.h"

namespace lf::serve {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using asio::ip::tcp;

struct MetricsServer::Impl : std::enable_shared_from_this<Impl> {
  Impl(asio::io_context& ioc, const Metrics& m) : ioc(ioc), metrics(m), acceptor(ioc) {}
  asio::io_context& ioc;
  const Metrics& metrics;
  tcp::acceptor acceptor;
  std::atomic<bool> stopping{false};  // set by Stop before it closes the acceptor

  asio::awaitable<void> do_accept() {
    auto self = shared_from_this();
    for (;;) {
      boost::system::error_code ec;
      tcp::socket s = co_await acceptor.async_accept(asio::make_strand(ioc), asio::redirect_error(asio::use_awaitable, ec));
      if (ec) {
        // Stop sets `stopping` before it closes the acceptor from another
        // thread: test the flag, not the acceptor, whose close may be running.
        if (stopping || ec == asio::error::operation_aborted) co_return;
        continue;
      }
      asio::co_spawn(s.get_executor(), serve(std::move(s)), asio::detached);
    }
  }

  asio::awaitable<void> serve(tcp::socket s) {
    beast::tcp_stream stream(std::move(s));
    stream.expires_after(std::chrono::seconds(5));
    beast::flat_buffer buf(8192);
    http::request_parser<http::empty_body> parser;
    parser.header_limit(8192);
    parser.body_limit(0);
    boost::system::error_code ec;
    co_await http::async_read(stream, buf, parser, asio::redirect_error(asio::use_awaitable, ec));
    if (ec) co_return;
    const auto& req = parser.get();
    http::response<http::string_body> res;
    res.version(req.version());
    res.keep_alive(false);
    res.set(http::field::server, "lfserve");
    std::string_view target(req.target().data(), req.target().size());
    if (req.method() == http::verb::get && (target == "/metrics" || target.substr(0, 9) == "/metrics?")) {
      res.result(http::status::ok);
      res.set(http::field::content_type, "text/plain; version=0.0.4; charset=utf-8");
      res.body() = metrics.RenderPrometheus();
    } else if (req.method() == http::verb::get && (target == "/ready" || target.substr(0, 7) == "/ready?")) {
      // Readiness for a balancer: 200 once the catalog is loaded, 503 while
      // loading or draining after SIGTERM.
      const auto r = static_cast<Readiness>(metrics.ready.load());
      res.result(r == Readiness::kReady ? http::status::ok : http::status::service_unavailable);
      res.set(http::field::content_type, "text/plain");
      res.body() = r == Readiness::kReady ? "ready\n" : r == Readiness::kDraining ? "draining\n" : "loading\n";
    } else {
      res.result(http::status::not_found);
      res.set(http::field::content_type, "text/plain");
      res.body() = "not found: try GET /metrics or GET /ready\n";
    }
    res.prepare_payload();
    co_await http::async_write(stream, res, asio::redirect_error(asio::use_awaitable, ec));
    stream.socket().shutdown(tcp::socket::shutdown_send, ec);
  }
};

MetricsServer::MetricsServer(asio::io_context& ioc, const Metrics& metrics)
    : impl_(std::make_shared<Impl>(ioc, metrics)) {}
MetricsServer::~MetricsServer() = default;

Status MetricsServer::Listen(const std::string& host, uint16_t port) {
  boost::system::error_code ec;
  auto addr = asio::ip::make_address(host, ec);
  if (ec) return Status::InvalidArgument("metrics address '" + host + "': " + ec.message());
  tcp::endpoint ep(addr, port);
  impl_->acceptor.open(ep.protocol(), ec);
  if (!ec) impl_->acceptor.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) impl_->acceptor.bind(ep, ec);
  if (!ec) impl_->acceptor.listen(asio::socket_base::max_listen_connections, ec);
  if (ec) return Status::IOError("metrics listen on " + host + ":" + std::to_string(port) + ": " + ec.message());
  return Status::Ok();
}

tcp::endpoint MetricsServer::local_endpoint() const { return impl_->acceptor.local_endpoint(); }

void MetricsServer::Start() {
  asio::co_spawn(impl_->acceptor.get_executor(), impl_->do_accept(), asio::detached);
}

void MetricsServer::Stop() {
  impl_->stopping = true;
  asio::post(impl_->acceptor.get_executor(), [impl = impl_] {
    boost::system::error_code ec;
    impl->acceptor.close(ec);
  });
}

}  // namespace lf::serve
