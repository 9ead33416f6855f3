// Fuzz target: client/lib/connection.h Connection::Receive, the client's frame
// reading (FrameDecoder) and its zero-copy chunk-frame split (SplitChunkFrame
// in connection.cc, reachable only through a socket) plus message validation.
// Each input is sent by a loopback "server" socket of this process to a fresh
// Connection, then the server side shuts down its writing half; the client
// reads until an error or the end of the stream.
// Input: [u8 flags][stream bytes]; flags bit 0: Receive with a chunk_data span.
// Invariants: every message returned validates against the limits; a chunk's
// data span (zero-copy path) is within the limit and only comes with a chunk
// whose data field is empty.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "client/lib/connection.h"
#include "protocol/framing.h"
#include "protocol/validate.h"
#include "tests/fuzz/fuzz_seeds.h"

namespace {

int ListenFd(uint16_t* port) {
  static int fd = -1;
  static uint16_t p = 0;
  if (fd < 0) {
    fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t len = sizeof a;
    if (fd < 0 || ::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 || ::listen(fd, 4) != 0 ||
        ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len) != 0) {
      std::perror("fuzz_client_receive: loopback listener");
      std::abort();
    }
    p = ntohs(a.sin_port);
  }
  *port = p;
  return fd;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0 || size > (64u << 10)) return 0;  // the loopback buffers hold 64 KiB without a reader
  const bool zero_copy = data[0] & 1;
  uint16_t port = 0;
  const int lfd = ListenFd(&port);
  lf::client::ConnectOptions o;
  o.port = port;
  o.limits.max_chunk_bytes = 1u << 20;
  o.limits.max_chunk_count = 1u << 16;
  auto conn = lf::client::Connection::Open(o);
  if (!conn.ok()) {
    std::fprintf(stderr, "fuzz_client_receive: %s\n", conn.status().ToString().c_str());
    std::abort();
  }
  const int sfd = ::accept4(lfd, nullptr, nullptr, SOCK_CLOEXEC);
  LF_FUZZ_CHECK(sfd >= 0);
  size_t at = 1;
  while (at < size) {
    ssize_t w = ::send(sfd, data + at, size - at, MSG_NOSIGNAL);
    LF_FUZZ_CHECK(w > 0);
    at += static_cast<size_t>(w);
  }
  ::shutdown(sfd, SHUT_WR);
  for (int k = 0; k < 100000; ++k) {
    std::span<const uint8_t> chunk_data;
    auto m = zero_copy ? (*conn)->Receive(2000, -1, &chunk_data) : (*conn)->Receive(2000, -1);
    if (!m.ok()) break;
    LF_FUZZ_CHECK(m->has_value());  // the peer closed: no timeout
    LF_FUZZ_CHECK(lf::proto::ValidateServerMessage(**m, o.limits).ok());
    if (!chunk_data.empty()) {
      LF_FUZZ_CHECK((*m)->has_chunk() && (*m)->chunk().data().empty());
      LF_FUZZ_CHECK(chunk_data.size() <= o.limits.max_chunk_bytes);
    }
  }
  // Reset instead of FIN: no TIME_WAIT sockets pile up over millions of inputs.
  linger l{1, 0};
  ::setsockopt(sfd, SOL_SOCKET, SO_LINGER, &l, sizeof l);
  ::close(sfd);
  return 0;
}

std::vector<lf::fuzz::Bytes> lf::fuzz::Seeds() {
  std::vector<Bytes> seeds;
  for (const Bytes* f : {&SppFile(0), &TwoSphereFile(16)})
    for (uint8_t flags : {0, 1}) {
      std::string stream;
      auto msgs = StreamMessages(*f);
      for (size_t i = 0; i < msgs.size(); ++i) {
        if (i > 4 && i + 2 < msgs.size()) continue;  // a few chunks are enough
        if (msgs[i].has_chunk() && (i & 1)) {  // the server's zero-copy form: header, then the data
          proto::Chunk meta = msgs[i].chunk();
          std::string d = meta.data();
          meta.clear_data();
          proto::AppendChunkFrameHeader(meta, d.size(), &stream);
          stream += d;
        } else {
          (void)proto::AppendFrame(msgs[i], 1u << 20, &stream);
        }
      }
      Bytes b;
      PutU8(&b, flags);
      PutBytes(&b, stream);
      seeds.push_back(b);
    }
  return seeds;
}
