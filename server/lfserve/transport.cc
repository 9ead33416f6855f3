#include "server/lfserve/transport.h"

#include <linux/sockios.h>
#include <sys/ioctl.h>

#include <boost/asio.hpp>

namespace lf::serve {

namespace asio = boost::asio;

Transport::Transport(tcp::socket socket, asio::ssl::context* tls) {
  if (tls) {
    tls_ = std::make_unique<asio::ssl::stream<tcp::socket>>(std::move(socket), *tls);
  } else {
    plain_.emplace(std::move(socket));
  }
}

asio::awaitable<void> Transport::Handshake(error_code& ec) {
  if (tls_) co_await tls_->async_handshake(asio::ssl::stream_base::server, asio::redirect_error(asio::use_awaitable, ec));
}

asio::awaitable<size_t> Transport::ReadSome(asio::mutable_buffer b, error_code& ec) {
  if (tls_) co_return co_await tls_->async_read_some(b, asio::redirect_error(asio::use_awaitable, ec));
  co_return co_await plain_->async_read_some(b, asio::redirect_error(asio::use_awaitable, ec));
}

asio::awaitable<size_t> Transport::Write(const std::vector<asio::const_buffer>& b, error_code& ec) {
  if (tls_) co_return co_await asio::async_write(*tls_, b, asio::redirect_error(asio::use_awaitable, ec));
  co_return co_await asio::async_write(*plain_, b, asio::redirect_error(asio::use_awaitable, ec));
}

size_t Transport::UnsentBytes() {
  int n = 0;
  if (::ioctl(socket().native_handle(), SIOCOUTQNSD, &n) != 0 || n < 0) return 0;
  return static_cast<size_t>(n);
}

asio::awaitable<void> Transport::WaitWritable(error_code& ec) {
  co_await socket().async_wait(tcp::socket::wait_write, asio::redirect_error(asio::use_awaitable, ec));
}

void Transport::ShutdownSend() {
  error_code ec;
  socket().shutdown(tcp::socket::shutdown_send, ec);
}

void Transport::Close() {
  error_code ec;
  socket().shutdown(tcp::socket::shutdown_both, ec);
  socket().close(ec);
}

}  // namespace lf::serve
