#include "server/lfserve/transport.h"

#include <linux/sockios.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <sys/uio.h>

#include <cerrno>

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

size_t Transport::TrySend(const std::vector<asio::const_buffer>& b, size_t limit, error_code& ec) {
  constexpr size_t kMaxIov = 1024;  // IOV_MAX on Linux
  iovec iov[kMaxIov];
  size_t total = 0, i = 0;
  while (i < b.size() && total < limit) {
    size_t k = 0, want = 0;
    for (size_t j = i; j < b.size() && k < kMaxIov && total + want < limit; ++j) {
      size_t n = std::min(b[j].size(), limit - total - want);
      iov[k].iov_base = const_cast<void*>(b[j].data());
      iov[k].iov_len = n;
      want += n;
      ++k;
    }
    msghdr msg{};
    msg.msg_iov = iov;
    msg.msg_iovlen = k;
    ssize_t r = ::sendmsg(socket().native_handle(), &msg, MSG_DONTWAIT | MSG_NOSIGNAL);
    if (r < 0) {
      if (errno == EINTR) continue;
      if (errno != EAGAIN && errno != EWOULDBLOCK) ec = error_code(errno, boost::system::system_category());
      return total;
    }
    total += static_cast<size_t>(r);
    if (static_cast<size_t>(r) < want) return total;  // the kernel is full
    i += k;
  }
  return total;
}

size_t Transport::UnsentBytes() {
  int n = 0;
  if (::ioctl(socket().native_handle(), SIOCOUTQNSD, &n) != 0 || n < 0) return 0;
  return static_cast<size_t>(n);
}

size_t Transport::Available() {
  int n = 0;
  if (::ioctl(socket().native_handle(), FIONREAD, &n) != 0 || n < 0) return 0;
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
