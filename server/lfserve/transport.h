// A session's byte stream: a TCP socket, or TLS over one. Coroutine steps that
// report errors in an error_code (never by exception).
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include <boost/asio/awaitable.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/ssl.hpp>

namespace lf::serve {

class Transport {
 public:
  using tcp = boost::asio::ip::tcp;
  using error_code = boost::system::error_code;

  // `tls` null: plain TCP.
  Transport(tcp::socket socket, boost::asio::ssl::context* tls);

  boost::asio::awaitable<void> Handshake(error_code& ec);  // TLS server handshake; plain: nothing
  boost::asio::awaitable<size_t> ReadSome(boost::asio::mutable_buffer b, error_code& ec);
  boost::asio::awaitable<size_t> Write(const std::vector<boost::asio::const_buffer>& b, error_code& ec);
  // Plain TCP only: writes at most `limit` bytes of `b` now, without waiting
  // (MSG_DONTWAIT); returns what the kernel took (0 when it took nothing). An
  // error other than would-block is set in `ec`.
  size_t TrySend(const std::vector<boost::asio::const_buffer>& b, size_t limit, error_code& ec);
  // Bytes the kernel holds that it has not sent yet (SIOCOUTQNSD; with TLS,
  // ciphertext). 0 when unknown.
  size_t UnsentBytes();
  // Bytes readable now (FIONREAD; with TLS, ciphertext). 0 when unknown.
  size_t Available();
  // Until the socket is writable: with TCP_NOTSENT_LOWAT set, until the kernel
  // holds fewer unsent bytes than the low-water mark.
  boost::asio::awaitable<void> WaitWritable(error_code& ec);
  void ShutdownSend();  // half-close (FIN) after the last frame
  void Close();         // cancels every pending operation
  tcp::socket& socket() { return tls_ ? tls_->next_layer() : *plain_; }
  bool tls() const { return tls_ != nullptr; }

 private:
  std::optional<tcp::socket> plain_;
  std::unique_ptr<boost::asio::ssl::stream<tcp::socket>> tls_;
};

}  // namespace lf::serve
