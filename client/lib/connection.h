// A blocking client connection to lfserve: TCP (optionally TLS), frames in
// and out, with timeouts. One thread at a time may Send and Receive; Abort()
// may be called from any thread (it cuts the connection, as a network fault
// would). POSIX sockets and OpenSSL directly, so it costs no Asio compile time.
//
//   LF_ASSIGN_OR_RETURN(auto conn, Connection::Open({.host = "127.0.0.1", .port = 7878}));
//   LF_ASSIGN_OR_RETURN(proto::Welcome w, conn->Handshake("", "me", 5000));
//   conn->Send(msg);  auto reply = conn->Receive(5000);
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>

#include "common/util/status.h"
#include "protocol/framing.h"
#include "protocol/lfproto.pb.h"
#include "protocol/validate.h"

typedef struct ssl_st SSL;
typedef struct ssl_ctx_st SSL_CTX;

namespace lf::client {

struct ConnectOptions {
  std::string host = "127.0.0.1";
  uint16_t port = 7878;
  bool tls = false;
  std::string tls_ca_file;      // PEM; empty: the system's trust store
  bool tls_verify = true;       // verify the certificate chain and the host name
  int connect_timeout_ms = 5000;
  int receive_buffer_bytes = 0;  // SO_RCVBUF; 0: the OS default
  size_t max_frame_bytes = (256u << 20) + 4096;  // largest server frame accepted
  proto::ServerLimits limits;
};

// A server Error message as a Status: "<ERROR_CODE>: <text>" with a fitting category.
Status StatusFromError(const proto::Error& e);

class Connection {
 public:
  static StatusOr<std::unique_ptr<Connection>> Open(const ConnectOptions& options);
  ~Connection();
  Connection(const Connection&) = delete;
  Connection& operator=(const Connection&) = delete;

  Status Send(const proto::ClientMessage& m);
  Status SendRaw(std::span<const uint8_t> bytes);  // for tests of bad input
  // The next message within `timeout_ms` (< 0: forever); nullopt on timeout or
  // when `wake_fd` (if >= 0) became readable. Unavailable when the server closed
  // the connection (after any complete frames), Corruption on a bad frame.
  StatusOr<std::optional<proto::ServerMessage>> Receive(int timeout_ms, int wake_fd = -1);
  // The same, but a Chunk's data is not copied into the message: its data
  // field stays empty and *chunk_data spans the bytes inside the receive
  // buffer, valid until the next call on this connection (empty for other
  // messages). Checked against the same limits as Receive.
  StatusOr<std::optional<proto::ServerMessage>> Receive(int timeout_ms, int wake_fd,
                                                        std::span<const uint8_t>* chunk_data);
  // Sends Hello and waits for Welcome; a server Error becomes the Status.
  StatusOr<proto::Welcome> Handshake(const std::string& access_token, const std::string& client_name, int timeout_ms);

  void Abort();  // any thread
  uint64_t bytes_received() const { return bytes_received_; }
  int fd() const { return fd_; }

 private:
  Connection() = default;
  // >0 bytes, 0 on orderly close, -1 error (errno-like text in *error), -2 would block/timeout.
  long ReadSome(uint8_t* p, size_t n, int timeout_ms, int wake_fd, std::string* error);
  Status WriteAll(const uint8_t* p, size_t n);

  int fd_ = -1;
  SSL_CTX* ssl_ctx_ = nullptr;
  SSL* ssl_ = nullptr;
  std::unique_ptr<proto::FrameDecoder> decoder_;
  proto::ServerLimits limits_;
  std::atomic<bool> aborted_{false};
  uint64_t bytes_received_ = 0;
  size_t read_hint_ = 4096;
  bool closed_by_peer_ = false;
};

}  // namespace lf::client
