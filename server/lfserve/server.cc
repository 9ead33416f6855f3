#include "server/lfserve/server.h"

#include <netinet/in.h>
#include <netinet/tcp.h>
#include <sys/socket.h>

#include <atomic>
#include <csignal>
#include <cstdio>
#include <thread>
#include <vector>

#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>

#include "common/util/log.h"
#include "protocol/framing.h"
#include "protocol/validate.h"
#include "server/lfserve/metrics.h"
#include "server/lfserve/metrics_server.h"
#include "server/lfserve/model_store.h"
#include "server/lfserve/session.h"
#include "server/lfserve/session_registry.h"

namespace lf::serve {

namespace asio = boost::asio;
using asio::ip::tcp;
using boost::system::error_code;

namespace {

std::string EndpointText(const tcp::endpoint& ep) {
  std::string h = ep.address().to_string();
  if (ep.address().is_v6()) h = "[" + h + "]";
  return h + ":" + std::to_string(ep.port());
}

}  // namespace

struct Server::Impl {
  explicit Impl(ServerConfig c)
      : config(std::move(c)),
        store(config.models_dir),
        registry(config.limits, metrics),
        ctx{config, store, metrics, registry, {}, gate},
        acceptor(ioc),
        signals(ioc, SIGINT, SIGTERM, SIGHUP),
        lease_signals(ioc, SIGIO),
        tls(asio::ssl::context::tls_server) {
    // SIGIO is handled from here on (lease breaks), so models may take leases.
    EnableModelLeases();
    ctx.client_limits.max_held_bitmap_bytes = static_cast<size_t>(config.limits.max_held_bitmap_bytes);
  }

  ServerConfig config;
  Metrics metrics;
  ModelStore store;
  SessionRegistry registry;
  Level0Gate gate;
  ServerContext ctx;
  asio::io_context ioc;
  tcp::acceptor acceptor;
  asio::signal_set signals;
  asio::signal_set lease_signals;  // SIGIO: a served file's read lease is being broken
  asio::ssl::context tls;
  std::unique_ptr<MetricsServer> metrics_server;
  std::vector<std::thread> reloads;
  std::atomic<bool> stopping{false};

  Status Setup() {
    LF_RETURN_IF_ERROR(store.Reload());
    UpdateModelGauges();
    if (config.tls()) {
      error_code ec;
      tls.set_options(asio::ssl::context::default_workarounds | asio::ssl::context::no_sslv2 |
                      asio::ssl::context::no_sslv3 | asio::ssl::context::no_tlsv1 | asio::ssl::context::no_tlsv1_1);
      tls.use_certificate_chain_file(config.tls_cert, ec);
      if (ec) return Status::InvalidArgument(config.tls_cert + ": TLS certificate: " + ec.message());
      tls.use_private_key_file(config.tls_key, asio::ssl::context::pem, ec);
      if (ec) return Status::InvalidArgument(config.tls_key + ": TLS key: " + ec.message());
    }
    std::string host;
    uint16_t port;
    LF_RETURN_IF_ERROR(SplitHostPort(config.listen, &host, &port));
    error_code ec;
    auto addr = asio::ip::make_address(host, ec);
    if (ec) return Status::InvalidArgument("listen address '" + host + "': " + ec.message());
    tcp::endpoint ep(addr, port);
    acceptor.open(ep.protocol(), ec);
    if (!ec) acceptor.set_option(asio::socket_base::reuse_address(true), ec);
    if (!ec) acceptor.bind(ep, ec);
    if (!ec) acceptor.listen(asio::socket_base::max_listen_connections, ec);
    if (ec) return Status::IOError("listen on " + config.listen + ": " + ec.message());
    if (!config.metrics_listen.empty()) {
      metrics_server = std::make_unique<MetricsServer>(ioc, metrics);
      LF_RETURN_IF_ERROR(SplitHostPort(config.metrics_listen, &host, &port));
      LF_RETURN_IF_ERROR(metrics_server->Listen(host, port));
    }
    return Status::Ok();
  }

  void UpdateModelGauges() {
    auto snap = store.snapshot();
    metrics.models.store(static_cast<int64_t>(snap->models.size()));
    metrics.models_skipped.store(static_cast<int64_t>(snap->skipped.size()));
  }

  // Refuses a connection with a fatal ERROR_LIMIT frame, over TLS when the
  // server speaks TLS (the client could not read a plain frame); the whole
  // exchange is bounded by 2 s, and at most kMaxTlsRejects TLS handshakes for
  // refused connections run at once (past that, a bare close).
  static constexpr int kMaxTlsRejects = 32;
  std::atomic<int> tls_rejects{0};
  asio::awaitable<void> Reject(tcp::socket s, std::string message) {
    proto::ServerMessage m = proto::MakeError(proto::ERROR_LIMIT, message, /*fatal=*/true);
    std::string frame;
    if (Status st = proto::AppendFrame(m, UINT32_MAX, &frame); !st.ok()) {
      log::Error("reject_frame_failed", {{"error", st.ToString()}});
      co_return;
    }
    error_code ec;
    asio::steady_timer t(s.get_executor());
    t.expires_after(std::chrono::seconds(2));
    if (config.tls()) {
      if (tls_rejects.fetch_add(1) >= kMaxTlsRejects) {
        tls_rejects.fetch_sub(1);
        s.close(ec);
        co_return;
      }
      asio::ssl::stream<tcp::socket> ts(std::move(s), tls);
      t.async_wait([&ts](error_code e) {
        if (!e) {
          error_code ignored;
          ts.lowest_layer().close(ignored);
        }
      });
      co_await ts.async_handshake(asio::ssl::stream_base::server, asio::redirect_error(asio::use_awaitable, ec));
      if (!ec) co_await asio::async_write(ts, asio::buffer(frame), asio::redirect_error(asio::use_awaitable, ec));
      if (!ec) co_await ts.async_shutdown(asio::redirect_error(asio::use_awaitable, ec));
      t.cancel();
      ts.lowest_layer().close(ec);
      tls_rejects.fetch_sub(1);
      co_return;
    }
    t.async_wait([&s](error_code e) {
      if (!e) {
        error_code ignored;
        s.close(ignored);
      }
    });
    co_await asio::async_write(s, asio::buffer(frame), asio::redirect_error(asio::use_awaitable, ec));
    s.shutdown(tcp::socket::shutdown_send, ec);
    uint8_t sink[256];
    while (!ec) co_await s.async_read_some(asio::buffer(sink), asio::redirect_error(asio::use_awaitable, ec));
    t.cancel();
    s.close(ec);
  }

  // Admits one accepted connection: options, limits, a session.
  void Admit(tcp::socket s) {
    error_code ec;
    tcp::endpoint remote = s.remote_endpoint(ec);
    if (ec) return;
    s.set_option(tcp::no_delay(true), ec);
    // How long the connection waited in the kernel's accept queue: the time
    // since the client's last segment (the handshake's ACK, or the Hello if it
    // came already), so a lower bound; jiffies.
    tcp_info ti{};
    socklen_t tl = sizeof ti;
    if (::getsockopt(s.native_handle(), IPPROTO_TCP, TCP_INFO, &ti, &tl) == 0) {
      metrics.accept_queue_ms.Observe(static_cast<double>(ti.tcpi_last_ack_recv));
    }
    // The writer takes the next chunk only when the kernel holds fewer unsent
    // bytes than this, so a view change reorders what has not gone out yet.
    int lowat = static_cast<int>(config.unsent_low_water());
    ::setsockopt(s.native_handle(), IPPROTO_TCP, TCP_NOTSENT_LOWAT, &lowat, sizeof lowat);
    if (config.limits.socket_send_buffer_bytes > 0) {
      s.set_option(asio::socket_base::send_buffer_size(static_cast<int>(config.limits.socket_send_buffer_bytes)), ec);
    }
    std::string address = remote.address().to_string();
    SessionRegistry::Admission a = registry.TryAdmit(address);
    if (a != SessionRegistry::Admission::kOk) {
      std::string why = a == SessionRegistry::Admission::kMaxClients
                            ? "too many connections: the server's limit of " + std::to_string(config.limits.max_clients) +
                                  " sessions is reached"
                        : a == SessionRegistry::Admission::kPerAddress
                            ? "too many connections from " + address + " (limit " +
                                  std::to_string(config.limits.max_connections_per_address) + ")"
                            : std::string("the server is shutting down");
      log::Info("connection_rejected", {{"peer", EndpointText(remote)}, {"reason", why}});
      metrics.CountError(proto::ERROR_LIMIT);
      auto ex = s.get_executor();
      asio::co_spawn(ex, Reject(std::move(s), why), asio::detached);
      return;
    }
    auto session = std::make_shared<Session>(ctx, std::move(s), config.tls() ? &tls : nullptr, address,
                                             EndpointText(remote));
    session->Start();
  }

  // One asynchronous accept, then whatever else is already in the backlog (up
  // to kAcceptBurst, non-blocking) in the same turn: a burst of connections is
  // not admitted one per turn of an event loop busy with other sessions.
  static constexpr int kAcceptBurst = 128;
  asio::awaitable<void> do_accept() {
    Level0Gate::Mark backlog_mark(gate);  // in while the last accept turn left connections waiting
    error_code nb;
    acceptor.non_blocking(true, nb);
    for (;;) {
      error_code ec;
      tcp::socket s = co_await acceptor.async_accept(asio::make_strand(ioc), asio::redirect_error(asio::use_awaitable, ec));
      if (ec) {
        // Stop sets `stopping` before it closes the acceptor from another
        // thread: test the flag, not the acceptor, whose close may be running.
        if (stopping || ec == asio::error::operation_aborted) co_return;
        log::Warn("accept_failed", {{"error", ec.message()}});
        if (ec == asio::error::no_descriptors) {
          asio::steady_timer t(ioc);
          t.expires_after(std::chrono::milliseconds(100));
          co_await t.async_wait(asio::redirect_error(asio::use_awaitable, ec));
        }
        continue;
      }
      Admit(std::move(s));
      bool drained = nb.failed();
      for (int i = 0; !nb && i < kAcceptBurst && !stopping; ++i) {
        tcp::socket more(asio::make_strand(ioc));
        acceptor.accept(more, ec);
        if (ec) {  // would_block: the backlog is empty (other errors: the async accept reports them)
          drained = true;
          break;
        }
        Admit(std::move(more));
      }
      // Level 0 first: connections still in the kernel's accept queue are on
      // their way to level 0 too, so writers past level 0 keep waiting.
      if (drained) {
        backlog_mark.Leave();
      } else {
        backlog_mark.Enter();
      }
    }
  }

  asio::awaitable<void> do_signals() {
    for (;;) {
      error_code ec;
      int sig = co_await signals.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      if (ec) co_return;
      if (sig == SIGHUP) {
        log::Info("catalog_reload", {{"dir", store.dir()}});
        metrics.catalog_reloads.fetch_add(1);
        reloads.emplace_back([this] {
          Status s = store.Reload();
          if (!s.ok()) log::Error("catalog_reload_failed", {{"error", s.ToString()}});
          UpdateModelGauges();
        });
        continue;
      }
      metrics.ready.store(static_cast<int64_t>(Readiness::kDraining));
      if (config.limits.drain_ms > 0) {
        // Draining: GET /ready answers 503 so a balancer stops sending new
        // sessions here; whatever still arrives is served, and live streams go on.
        log::Info("drain", {{"signal", sig}, {"drain_ms", config.limits.drain_ms}, {"sessions", registry.size()}});
        asio::steady_timer t(ioc);
        t.expires_after(std::chrono::milliseconds(config.limits.drain_ms));
        co_await t.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      }
      log::Info("shutdown", {{"signal", sig}, {"sessions", registry.size()}});
      co_await Stop();
      co_return;
    }
  }

  asio::awaitable<void> do_lease_signals() {
    for (;;) {
      error_code ec;
      co_await lease_signals.async_wait(asio::redirect_error(asio::use_awaitable, ec));
      if (ec) co_return;
      BreakLeases();
    }
  }

  asio::awaitable<void> Stop() {
    stopping = true;
    error_code ec;
    acceptor.close(ec);
    if (metrics_server) metrics_server->Stop();
    registry.ShutdownAll(proto::ERROR_SHUTTING_DOWN, "the server is shutting down");
    auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(config.limits.shutdown_grace_ms);
    asio::steady_timer t(ioc);
    while (registry.size() > 0 && std::chrono::steady_clock::now() < deadline) {
      t.expires_after(std::chrono::milliseconds(20));
      co_await t.async_wait(asio::redirect_error(asio::use_awaitable, ec));
    }
    log::Info("shutdown_done", {{"sessions_left", registry.size()}});
    ioc.stop();
  }

  int Run() {
    Status s = Setup();
    if (!s.ok()) {
      std::fprintf(stderr, "lfserve: %s\n", s.ToString().c_str());
      return 1;
    }
    // The catalog is loaded (Setup): ready for GET /ready.
    metrics.ready.store(static_cast<int64_t>(Readiness::kReady));
    if (metrics_server) {
      std::printf("metrics on %s\n", EndpointText(metrics_server->local_endpoint()).c_str());
      metrics_server->Start();
    }
    std::printf("listening on %s\n", EndpointText(acceptor.local_endpoint()).c_str());
    std::fflush(stdout);
    log::Info("listening", {{"address", EndpointText(acceptor.local_endpoint())}, {"tls", config.tls()},
                            {"threads", config.threads}, {"token", !config.access_token.empty()}});
    asio::co_spawn(ioc, do_accept(), asio::detached);
    asio::co_spawn(ioc, do_signals(), asio::detached);
    asio::co_spawn(ioc, do_lease_signals(), asio::detached);
    std::vector<std::thread> pool;
    for (int64_t i = 1; i < config.threads; ++i) pool.emplace_back([this] { ioc.run(); });
    ioc.run();
    for (auto& t : pool) t.join();
    for (auto& t : reloads) t.join();
    return 0;
  }
};

Server::Server(ServerConfig config) : impl_(std::make_unique<Impl>(std::move(config))) {}
Server::~Server() = default;
int Server::Run() { return impl_->Run(); }

}  // namespace lf::serve
