#include "tests/server/test_support.h"

#include <fcntl.h>
#include <netdb.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "server/lfserve/model_store.h"
#include "common/codec/model_header.pb.h"
#include "common/geometry/patch_id.h"
#include "common/util/file.h"

namespace lf::testing {
namespace {

using Clock = std::chrono::steady_clock;

std::vector<uint8_t> Payload(std::mt19937& rng, size_t n, bool compressible) {
  std::vector<uint8_t> p(n);
  if (compressible) {
    uint8_t a = static_cast<uint8_t>(rng()), b = static_cast<uint8_t>(rng());
    for (size_t i = 0; i < n; ++i) p[i] = static_cast<uint8_t>(i % 7 == 0 ? a : b + i / 64);
  } else {
    for (auto& x : p) x = static_cast<uint8_t>(rng());
  }
  return p;
}

std::vector<uint8_t> Header(codec::ModelKind kind, const std::string& name, const std::vector<uint32_t>& per_level,
                            size_t codebook_bytes = 0) {
  model::ModelHeader h;
  h.set_kind(codec::ToProtoKind(kind));
  h.set_name(name);
  h.set_scene("synthetic");
  h.mutable_bounds()->set_radius(1);
  h.mutable_transform()->set_scale(1);
  h.set_max_level(static_cast<uint32_t>(per_level.size() - 1));
  for (uint32_t n : per_level) h.add_nodes_per_level(n);
  h.set_build_json("{\"synthetic\":true}");
  if (codebook_bytes > 0) {  // a 2SP block codebook's shape: 48 bytes per entry
    model::Codebook* cb = h.add_codebooks();
    cb->set_name("2sp_block_rgb_residual");
    cb->set_dimension(48);
    cb->set_count(static_cast<uint32_t>((codebook_bytes + 47) / 48));
    cb->set_encoding(model::Codebook::UINT8);
    std::string data(cb->count() * 48, '\0');
    for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<char>(i * 131 + 17);
    cb->set_data(data);
  }
  std::string s = h.SerializeAsString();
  return {s.begin(), s.end()};
}

SyntheticModel Finish(codec::ModelWriter& w, codec::ModelKind kind, const std::string& dir, const std::string& name,
                      const std::vector<uint32_t>& per_level, size_t codebook_bytes = 0) {
  SyntheticModel m;
  m.name = name;
  m.path = dir + "/" + name + ".lfm";
  m.kind = kind;
  m.chunks_per_level = per_level;
  std::vector<uint8_t> header = Header(kind, name, per_level, codebook_bytes);
  Status s = w.Finish(m.path, header);
  if (!s.ok()) {
    std::fprintf(stderr, "synthetic model: %s\n", s.ToString().c_str());
    std::abort();
  }
  m.bytes = *ReadFileBytes(m.path);
  return m;
}

}  // namespace

void AddSyntheticSppFlags(Flags* f, int* levels, int64_t* chunk_bytes) {
  f->Add("--levels", levels, "SPP levels of the synthetic model (20 * 4^l pencils each)");
  f->Add("--chunk-bytes", chunk_bytes, "bytes per pencil chunk (incompressible half, compressible half)");
}

std::string MakeTempDir(const std::string& prefix) {
  const char* t = std::getenv("TMPDIR");
  std::string tmpl = std::string(t && *t ? t : "/tmp") + "/" + prefix + "XXXXXX";
  std::vector<char> buf(tmpl.begin(), tmpl.end());
  buf.push_back('\0');
  if (!::mkdtemp(buf.data())) std::abort();
  return buf.data();
}

SyntheticModel WriteSppModel(const std::string& dir, const std::string& name, int levels, size_t bytes_per_chunk,
                             uint32_t seed) {
  std::mt19937 rng(seed);
  codec::ModelWriter w(codec::ModelKind::kSpherePlane);
  std::vector<uint32_t> per_level;
  for (int l = 0; l < levels; ++l) {
    uint32_t n = 20u << (2 * l);
    per_level.push_back(n);
    for (uint32_t d = 0; d < n; ++d) {
      uint64_t key = geometry::PatchId::FromDense(l, d).id();
      Status s = w.AddChunk(l, key, Payload(rng, bytes_per_chunk + rng() % 64, d % 2 == 0), 3);
      if (!s.ok()) std::abort();
    }
  }
  return Finish(w, codec::ModelKind::kSpherePlane, dir, name, per_level);
}

SyntheticModel WriteTwoSphereModel(const std::string& dir, const std::string& name,
                                   const std::vector<uint32_t>& chunks_per_level, size_t bytes_per_chunk,
                                   uint32_t seed, size_t codebook_bytes) {
  std::mt19937 rng(seed);
  codec::ModelWriter w(codec::ModelKind::kTwoSphere);
  for (size_t l = 0; l < chunks_per_level.size(); ++l) {
    uint32_t n = chunks_per_level[l];
    for (uint32_t c = 0; c < n; ++c) {
      uint64_t first = 3600ull * c / n, last = 3600ull * (c + 1) / n - 1;
      Status s = w.AddChunk(static_cast<uint32_t>(l), (first << 32) | last,
                            Payload(rng, bytes_per_chunk + rng() % 64, c % 2 == 1), 3);
      if (!s.ok()) std::abort();
    }
  }
  return Finish(w, codec::ModelKind::kTwoSphere, dir, name, chunks_per_level, codebook_bytes);
}

StatusOr<std::unique_ptr<ServerProcess>> ServerProcess::Start(std::vector<std::string> args, const std::string& binary) {
  bool has_listen = false;
  for (const auto& a : args) has_listen |= a == "--listen" || a.rfind("--listen=", 0) == 0;
  if (!has_listen) {
    args.push_back("--listen");
    args.push_back("127.0.0.1:0");
  }
  std::unique_ptr<ServerProcess> p(new ServerProcess());
  static int counter = 0;
  p->log_path_ = MakeTempDir("lfserve-log-") + "/stderr-" + std::to_string(++counter) + ".log";
  int out[2];
  if (::pipe2(out, O_CLOEXEC) != 0) return Status::IOError("pipe");
  pid_t pid = ::fork();
  if (pid < 0) return Status::IOError("fork");
  if (pid == 0) {
    int err = ::open(p->log_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    ::dup2(out[1], 1);
    if (err >= 0) ::dup2(err, 2);
    std::vector<char*> argv;
    std::string bin = binary.empty() ? std::string(LFSERVE_PATH) : binary;
    argv.push_back(bin.data());
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    ::execv(bin.c_str(), argv.data());
    ::_exit(127);
  }
  ::close(out[1]);
  p->pid_ = pid;
  std::string buf;
  auto deadline = Clock::now() + std::chrono::seconds(30);
  while (Clock::now() < deadline) {
    pollfd fd{out[0], POLLIN, 0};
    int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now()).count());
    if (::poll(&fd, 1, std::max(left, 0)) <= 0) break;
    char c[256];
    long n = ::read(out[0], c, sizeof c);
    if (n <= 0) break;
    buf.append(c, n);
    size_t pos;
    while ((pos = buf.find('\n')) != std::string::npos) {
      std::string line = buf.substr(0, pos);
      buf.erase(0, pos + 1);
      if (line.rfind("metrics on ", 0) == 0) p->metrics_ = line.substr(11);
      if (line.rfind("listening on ", 0) == 0) {
        std::string hp = line.substr(13);
        size_t colon = hp.rfind(':');
        p->host_ = hp.substr(0, colon);
        p->port_ = static_cast<uint16_t>(std::stoi(hp.substr(colon + 1)));
        ::close(out[0]);
        return p;
      }
    }
  }
  ::close(out[0]);
  std::string log = p->Log();
  return Status::Unavailable("lfserve did not print 'listening on': " + log);
}

ServerProcess::~ServerProcess() {
  std::lock_guard<std::mutex> lock(mu_);
  if (RunningLocked()) {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, &status_, 0);
  }
}

bool ServerProcess::running() {
  std::lock_guard<std::mutex> lock(mu_);
  return RunningLocked();
}

bool ServerProcess::RunningLocked() {
  if (pid_ < 0 || status_ != -1) return false;
  int st;
  pid_t r = ::waitpid(pid_, &st, WNOHANG);
  if (r == pid_) {
    status_ = st;
    return false;
  }
  return true;
}

void ServerProcess::Signal(int sig) {
  if (running()) ::kill(pid_, sig);
}

int ServerProcess::Stop(int sig, int timeout_ms) {
  if (running()) ::kill(pid_, sig);
  auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (running()) {
    if (Clock::now() > deadline) return -1;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  std::lock_guard<std::mutex> lock(mu_);
  if (WIFEXITED(status_)) return WEXITSTATUS(status_);
  if (WIFSIGNALED(status_)) return 128 + WTERMSIG(status_);
  return -1;
}

std::string ServerProcess::Log() const {
  std::ifstream f(log_path_);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

bool ServerProcess::WaitForLog(const std::string& needle, int timeout_ms) const {
  auto deadline = Clock::now() + std::chrono::milliseconds(timeout_ms);
  while (Clock::now() < deadline) {
    if (Log().find(needle) != std::string::npos) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return Log().find(needle) != std::string::npos;
}

int64_t ServerProcess::RssKiB() const {
  std::ifstream f("/proc/" + std::to_string(pid_) + "/status");
  std::string line;
  while (std::getline(f, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::stoll(line.substr(6));
  }
  return -1;
}

StatusOr<std::string> HttpGet(const std::string& address, const std::string& path) {
  size_t colon = address.rfind(':');
  std::string host = address.substr(0, colon), port = address.substr(colon + 1);
  addrinfo hints{};
  hints.ai_socktype = SOCK_STREAM;
  addrinfo* res;
  if (::getaddrinfo(host.c_str(), port.c_str(), &hints, &res) != 0) return Status::NotFound(address);
  int fd = ::socket(res->ai_family, SOCK_STREAM, 0);
  int r = ::connect(fd, res->ai_addr, res->ai_addrlen);
  ::freeaddrinfo(res);
  if (r != 0) {
    ::close(fd);
    return Status::Unavailable("connect " + address);
  }
  std::string req = "GET " + path + " HTTP/1.1\r\nHost: " + host + "\r\nConnection: close\r\n\r\n";
  (void)!::write(fd, req.data(), req.size());
  std::string out;
  char buf[4096];
  for (;;) {
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, 10000) <= 0) break;
    long n = ::read(fd, buf, sizeof buf);
    if (n <= 0) break;
    out.append(buf, n);
  }
  ::close(fd);
  return out;
}

proto::Chunk WireChunk(const codec::ModelReader& r, uint32_t i, uint32_t stream_id) {
  proto::Chunk w = serve::ChunkFrameMeta(r.chunks()[i], stream_id);
  auto d = r.stored_chunk(i);
  w.set_data(d.data(), d.size());
  return w;
}

}  // namespace lf::testing
