// Shared by the lfserve and client tests: synthetic model files written with
// lf::codec::ModelWriter (so the tests never wait for the real builders), and
// a real lfserve process on 127.0.0.1 with a free port.
#pragma once

#include <sys/types.h>

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "common/codec/model_file.h"
#include "common/util/flags.h"
#include "common/util/status.h"
#include "protocol/lfproto.pb.h"

namespace lf::testing {

struct SyntheticModel {
  std::string name, path;
  codec::ModelKind kind;
  std::vector<uint8_t> bytes;              // the file
  std::vector<uint32_t> chunks_per_level;
};

// A fresh directory under $TMPDIR (or /tmp).
std::string MakeTempDir(const std::string& prefix);

// SPP: levels 0..levels-1, every pencil of each level (20 * 4^l), in dense
// order; key = the pencil's PatchId value. Payloads are deterministic, half of
// them compressible.
SyntheticModel WriteSppModel(const std::string& dir, const std::string& name, int levels, size_t bytes_per_chunk,
                             uint32_t seed = 1);
// --levels and --chunk-bytes of the benchmarks that stream a WriteSppModel:
// its levels and bytes per chunk.
void AddSyntheticSppFlags(Flags* f, int* levels, int64_t* chunk_bytes);

// 2SP: chunks_per_level[l] chunks per level, each an even share of the 3,600
// top-level pairs: key = (first_pair << 32) | last_pair. codebook_bytes > 0:
// the header holds a block codebook of about that many bytes (its last field,
// as lfbuild writes it), which protocol 2 defers.
SyntheticModel WriteTwoSphereModel(const std::string& dir, const std::string& name,
                                   const std::vector<uint32_t>& chunks_per_level, size_t bytes_per_chunk,
                                   uint32_t seed = 2, size_t codebook_bytes = 0);

class ServerProcess {
 public:
  // Starts `LFSERVE_PATH args...`, adding `--listen 127.0.0.1:0` unless args
  // hold a --listen, and waits (up to 30 s) for "listening on HOST:PORT".
  // `binary`: another lfserve build instead (side-by-side comparisons).
  static StatusOr<std::unique_ptr<ServerProcess>> Start(std::vector<std::string> args,
                                                        const std::string& binary = "");
  ~ServerProcess();  // SIGKILL if still running

  uint16_t port() const { return port_; }
  const std::string& host() const { return host_; }
  const std::string& metrics_address() const { return metrics_; }  // "HOST:PORT" or empty
  pid_t pid() const { return pid_; }
  // running(), Stop() and Signal() may be called from several threads at once
  // (a test's client callback stops the server while the test body polls).
  bool running();
  // Sends `sig` and waits up to timeout_ms for the exit; returns the exit
  // status (WEXITSTATUS, or 128 + signal), -1 on timeout.
  int Stop(int sig, int timeout_ms);
  void Signal(int sig);
  std::string Log() const;  // everything the server wrote to stderr
  bool WaitForLog(const std::string& needle, int timeout_ms) const;
  int64_t RssKiB() const;   // VmRSS of the process

 private:
  pid_t pid_ = -1;
  uint16_t port_ = 0;
  std::string host_, metrics_, log_path_;
  bool RunningLocked();  // mu_ held
  std::mutex mu_;        // guards status_ and the reaping of pid_
  int status_ = -1;
};

// Chunk `i` of `r` as lfserve sends it: its ChunkFrameMeta and stored bytes.
proto::Chunk WireChunk(const codec::ModelReader& r, uint32_t i, uint32_t stream_id = 1);

// GET http://address/path over a plain socket; the whole response (headers and body).
StatusOr<std::string> HttpGet(const std::string& address, const std::string& path);

}  // namespace lf::testing
