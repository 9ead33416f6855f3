#include "client/lib/connection.h"

#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <openssl/err.h>
#include <openssl/ssl.h>
#include <openssl/x509v3.h>

#include <cerrno>
#include <chrono>
#include <csignal>
#include <cstring>

namespace lf::client {
namespace {

using Clock = std::chrono::steady_clock;

std::string SslErrorText() {
  unsigned long e = ERR_get_error();
  if (e == 0) return "unknown TLS error";
  char buf[256];
  ERR_error_string_n(e, buf, sizeof buf);
  ERR_clear_error();
  return buf;
}

int RemainingMs(Clock::time_point deadline) {
  auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count();
  return left < 0 ? 0 : static_cast<int>(left);
}

// Reads a varint at *p (< end); false if truncated or longer than 10 bytes.
bool ReadVarint(const uint8_t** p, const uint8_t* end, uint64_t* v) {
  *v = 0;
  for (int shift = 0; shift < 64 && *p < end; shift += 7) {
    uint8_t b = *(*p)++;
    *v |= static_cast<uint64_t>(b & 0x7F) << shift;
    if (!(b & 0x80)) return true;
  }
  return false;
}

constexpr uint8_t kChunkTag = (proto::ServerMessage::kChunkFieldNumber << 3) | 2;
constexpr uint64_t kDataTag = (proto::Chunk::kDataFieldNumber << 3) | 2;

// The zero-copy form of a chunk frame as lfserve writes it:
//   tag(ServerMessage.chunk) . varint(len) . [Chunk fields] . tag(data) . varint(n) . n bytes
// with `data` last and ending the frame. On success *meta_end is where the
// data tag starts inside the Chunk (so [body, meta_end) parses as the Chunk
// without data) and *data spans the data. False for any other layout (the
// caller then parses the frame the ordinary way, which reports any error).
bool SplitChunkFrame(std::span<const uint8_t> frame, std::span<const uint8_t>* meta,
                     std::span<const uint8_t>* data) {
  const uint8_t* p = frame.data();
  const uint8_t* end = p + frame.size();
  if (frame.empty() || *p++ != kChunkTag) return false;
  uint64_t len;
  if (!ReadVarint(&p, end, &len) || len != static_cast<uint64_t>(end - p)) return false;
  const uint8_t* body = p;
  while (p < end) {
    const uint8_t* field = p;
    uint64_t tag, v;
    if (!ReadVarint(&p, end, &tag)) return false;
    switch (tag & 7) {
      case 0:
        if (!ReadVarint(&p, end, &v)) return false;
        break;
      case 1:
        if (end - p < 8) return false;
        p += 8;
        break;
      case 5:
        if (end - p < 4) return false;
        p += 4;
        break;
      case 2:
        if (!ReadVarint(&p, end, &v) || v > static_cast<uint64_t>(end - p)) return false;
        if (tag == kDataTag) {
          if (v != static_cast<uint64_t>(end - p)) return false;  // data must end the frame
          *meta = {body, field};
          *data = {p, end};
          return true;
        }
        p += v;
        break;
      default:
        return false;
    }
  }
  return false;  // no data field
}

}  // namespace

Status StatusFromError(const proto::Error& e) {
  std::string text = proto::ErrorCode_Name(e.code()) + ": " + e.message();
  switch (e.code()) {
    case proto::ERROR_UNKNOWN_MODEL: return Status::NotFound(text);
    case proto::ERROR_LIMIT: return Status::ResourceExhausted(text);
    case proto::ERROR_TIMEOUT:
    case proto::ERROR_SHUTTING_DOWN: return Status::Unavailable(text);
    case proto::ERROR_BAD_FRAME:
    case proto::ERROR_BAD_MESSAGE: return Status::Corruption(text);
    case proto::ERROR_INTERNAL: return Status::Internal(text);
    default: return Status::InvalidArgument(text);
  }
}

StatusOr<std::unique_ptr<Connection>> Connection::Open(const ConnectOptions& o) {
  std::unique_ptr<Connection> c(new Connection());
  c->limits_ = o.limits;
  c->decoder_ = std::make_unique<proto::FrameDecoder>(o.max_frame_bytes, 16 * 1024);
  const std::string where = o.host + ":" + std::to_string(o.port);
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res = nullptr;
  int g = ::getaddrinfo(o.host.c_str(), std::to_string(o.port).c_str(), &hints, &res);
  if (g != 0) return Status::NotFound(where + ": " + gai_strerror(g));
  auto deadline = Clock::now() + std::chrono::milliseconds(o.connect_timeout_ms);
  std::string last_error = "no address";
  for (addrinfo* a = res; a; a = a->ai_next) {
    int fd = ::socket(a->ai_family, a->ai_socktype | SOCK_CLOEXEC | SOCK_NONBLOCK, a->ai_protocol);
    if (fd < 0) {
      last_error = std::strerror(errno);
      continue;
    }
    if (o.receive_buffer_bytes > 0) {
      ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &o.receive_buffer_bytes, sizeof o.receive_buffer_bytes);
    }
    int r = ::connect(fd, a->ai_addr, a->ai_addrlen);
    if (r != 0 && errno == EINPROGRESS) {
      pollfd p{fd, POLLOUT, 0};
      r = ::poll(&p, 1, RemainingMs(deadline));
      if (r == 1) {
        int err = 0;
        socklen_t len = sizeof err;
        ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &err, &len);
        r = err == 0 ? 0 : -1;
        if (err) errno = err;
      } else {
        if (r == 0) errno = ETIMEDOUT;
        r = -1;
      }
    }
    if (r != 0) {
      last_error = std::strerror(errno);
      ::close(fd);
      continue;
    }
    ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
    int one = 1;
    ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    timeval tv{60, 0};  // a safety net under the poll-based timeouts
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
    c->fd_ = fd;
    break;
  }
  ::freeaddrinfo(res);
  if (c->fd_ < 0) return Status::Unavailable("cannot connect to " + where + ": " + last_error);

  if (o.tls) {
    // SSL_write may raise SIGPIPE on a closed socket; a process that did not
    // choose a SIGPIPE policy gets "ignore".
    struct sigaction old {};
    if (::sigaction(SIGPIPE, nullptr, &old) == 0 && old.sa_handler == SIG_DFL) std::signal(SIGPIPE, SIG_IGN);
    c->ssl_ctx_ = SSL_CTX_new(TLS_client_method());
    if (!c->ssl_ctx_) return Status::Internal("TLS: " + SslErrorText());
    SSL_CTX_set_min_proto_version(c->ssl_ctx_, TLS1_2_VERSION);
    if (o.tls_verify) {
      SSL_CTX_set_verify(c->ssl_ctx_, SSL_VERIFY_PEER, nullptr);
      int ok = o.tls_ca_file.empty() ? SSL_CTX_set_default_verify_paths(c->ssl_ctx_)
                                     : SSL_CTX_load_verify_locations(c->ssl_ctx_, o.tls_ca_file.c_str(), nullptr);
      if (ok != 1) return Status::InvalidArgument("TLS CA file '" + o.tls_ca_file + "': " + SslErrorText());
    }
    c->ssl_ = SSL_new(c->ssl_ctx_);
    SSL_set_fd(c->ssl_, c->fd_);
    SSL_set_tlsext_host_name(c->ssl_, o.host.c_str());
    if (o.tls_verify) SSL_set1_host(c->ssl_, o.host.c_str());
    if (SSL_connect(c->ssl_) != 1) {
      long v = SSL_get_verify_result(c->ssl_);
      std::string why = v != X509_V_OK ? X509_verify_cert_error_string(v) : SslErrorText();
      return Status::Unavailable("TLS handshake with " + where + " failed: " + why);
    }
  }
  return c;
}

Connection::~Connection() {
  if (ssl_) SSL_free(ssl_);
  if (ssl_ctx_) SSL_CTX_free(ssl_ctx_);
  if (fd_ >= 0) ::close(fd_);
}

void Connection::Abort() {
  aborted_ = true;
  if (fd_ >= 0) ::shutdown(fd_, SHUT_RDWR);
}

Status Connection::WriteAll(const uint8_t* p, size_t n) {
  if (aborted_) return Status::Unavailable("connection aborted");
  while (n > 0) {
    long w;
    if (ssl_) {
      w = SSL_write(ssl_, p, static_cast<int>(std::min<size_t>(n, 1 << 30)));
      if (w <= 0) return Status::Unavailable("TLS write failed: " + SslErrorText());
    } else {
      w = ::send(fd_, p, n, MSG_NOSIGNAL);
      if (w < 0) {
        if (errno == EINTR) continue;
        return Status::Unavailable(std::string("write failed: ") + std::strerror(errno));
      }
    }
    p += w;
    n -= static_cast<size_t>(w);
  }
  return Status::Ok();
}

Status Connection::Send(const proto::ClientMessage& m) {
  std::string frame;
  LF_RETURN_IF_ERROR(proto::AppendFrame(m, UINT32_MAX, &frame));
  return WriteAll(reinterpret_cast<const uint8_t*>(frame.data()), frame.size());
}

Status Connection::SendRaw(std::span<const uint8_t> bytes) { return WriteAll(bytes.data(), bytes.size()); }

long Connection::ReadSome(uint8_t* p, size_t n, int timeout_ms, int wake_fd, std::string* error) {
  if (!(ssl_ && SSL_pending(ssl_) > 0)) {
    pollfd fds[2] = {{fd_, POLLIN, 0}, {wake_fd, POLLIN, 0}};
    int r;
    do {
      r = ::poll(fds, wake_fd >= 0 ? 2 : 1, timeout_ms);
    } while (r < 0 && errno == EINTR);
    if (r < 0) {
      *error = std::strerror(errno);
      return -1;
    }
    if (r == 0) return -2;
    if (!(fds[0].revents & (POLLIN | POLLHUP | POLLERR))) return -2;  // woken
  }
  if (ssl_) {
    int k = SSL_read(ssl_, p, static_cast<int>(std::min<size_t>(n, 1 << 30)));
    if (k > 0) return k;
    int e = SSL_get_error(ssl_, k);
    if (e == SSL_ERROR_ZERO_RETURN || (e == SSL_ERROR_SYSCALL && errno == 0)) return 0;
    if (e == SSL_ERROR_WANT_READ) return -2;
    *error = "TLS read failed: " + SslErrorText();
    return -1;
  }
  for (;;) {
    long k = ::recv(fd_, p, n, 0);
    if (k >= 0) return k;
    if (errno == EINTR) continue;
    if (errno == EAGAIN || errno == EWOULDBLOCK) return -2;
    *error = std::strerror(errno);
    return -1;
  }
}

StatusOr<std::optional<proto::ServerMessage>> Connection::Receive(int timeout_ms, int wake_fd) {
  return Receive(timeout_ms, wake_fd, nullptr);
}

StatusOr<std::optional<proto::ServerMessage>> Connection::Receive(int timeout_ms, int wake_fd,
                                                                  std::span<const uint8_t>* chunk_data) {
  if (chunk_data) *chunk_data = {};
  auto deadline = timeout_ms < 0 ? Clock::time_point::max() : Clock::now() + std::chrono::milliseconds(timeout_ms);
  for (;;) {
    // After Abort, what is buffered is dropped too, as a real cut would lose it.
    if (aborted_) return Status::Unavailable("connection aborted");
    std::span<const uint8_t> f;
    switch (decoder_->Next(&f)) {
      case proto::FrameDecoder::Result::kFrame: {
        std::span<const uint8_t> meta, data;
        if (chunk_data && SplitChunkFrame(f, &meta, &data)) {
          if (data.size() > limits_.max_chunk_bytes) {
            return Status::InvalidArgument("chunk.data is " + std::to_string(data.size()) +
                                           " bytes, over the limit of " + std::to_string(limits_.max_chunk_bytes));
          }
          proto::ServerMessage m;
          if (!m.mutable_chunk()->ParseFromArray(meta.data(), static_cast<int>(meta.size()))) {
            return Status::Corruption("frame of " + std::to_string(f.size()) + " bytes is not a ServerMessage");
          }
          LF_RETURN_IF_ERROR(proto::ValidateServerMessage(m, limits_));
          LF_RETURN_IF_ERROR(proto::CheckChunkRawSize(m.chunk().raw_size(), data.size(), m.chunk().compression(), limits_));
          *chunk_data = data;
          return std::optional<proto::ServerMessage>(std::move(m));
        }
        LF_ASSIGN_OR_RETURN(proto::ServerMessage m, proto::ParseServerMessage(f, limits_));
        return std::optional<proto::ServerMessage>(std::move(m));
      }
      case proto::FrameDecoder::Result::kError:
        return decoder_->status();
      case proto::FrameDecoder::Result::kNeedMore:
        break;
    }
    if (closed_by_peer_) {
      Status s = decoder_->Finish();
      if (!s.ok()) return s;
      return Status::Unavailable(aborted_ ? "connection aborted" : "the server closed the connection");
    }
    // Reads grow while they fill the buffer (a stream in full flow), so an idle
    // connection stays small and a busy one makes few system calls.
    std::span<uint8_t> room = decoder_->Prepare(read_hint_);
    std::string error;
    int wait = timeout_ms < 0 ? -1 : RemainingMs(deadline);
    long n = ReadSome(room.data(), room.size(), wait, wake_fd, &error);
    if (n == -2) return std::optional<proto::ServerMessage>();
    if (n == 0) {
      closed_by_peer_ = true;
      continue;
    }
    if (n < 0) {
      closed_by_peer_ = true;
      if (decoder_->InPartialFrame() || aborted_) {
        return Status::Unavailable(aborted_ ? "connection aborted" : "connection lost: " + error);
      }
      return Status::Unavailable("connection lost: " + error);
    }
    decoder_->Commit(static_cast<size_t>(n));
    bytes_received_ += static_cast<uint64_t>(n);
    if (static_cast<size_t>(n) == room.size()) read_hint_ = std::min<size_t>(read_hint_ * 2, 1 << 20);
  }
}

StatusOr<proto::Welcome> Connection::Handshake(const std::string& token, const std::string& name, int timeout_ms) {
  proto::ClientMessage hello;
  // Version 1: this library reads the whole model header from StreamStart
  // (it does not take protocol 2's HeaderRest); every server speaks 1.
  hello.mutable_hello()->set_protocol_version(proto::kProtocolVersion1);
  hello.mutable_hello()->set_client_name(name);
  hello.mutable_hello()->set_access_token(token);
  LF_RETURN_IF_ERROR(Send(hello));
  LF_ASSIGN_OR_RETURN(std::optional<proto::ServerMessage> m, Receive(timeout_ms));
  if (!m) return Status::Unavailable("no answer to hello within " + std::to_string(timeout_ms) + " ms");
  if (m->has_error()) return StatusFromError(m->error());
  if (!m->has_welcome()) return Status::Corruption(std::string("expected welcome, got ") + proto::MessageName(*m));
  return m->welcome();
}

}  // namespace lf::client
