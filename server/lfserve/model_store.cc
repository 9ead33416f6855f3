#include "server/lfserve/model_store.h"

#include <dirent.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "common/util/checksum.h"
#include "common/util/log.h"
#include "protocol/framing.h"
#include "server/lfserve/stream_start_frame.h"

namespace lf::serve {

proto::Chunk ChunkFrameMeta(const codec::ChunkInfo& c, uint32_t stream_id) {
  proto::Chunk meta;
  meta.set_stream_id(stream_id);
  meta.set_index(c.index);
  meta.set_level(c.level);
  meta.set_key(c.key);
  meta.set_offset(c.offset);
  meta.set_raw_size(c.raw_size);
  meta.set_crc32c(c.crc32c);
  meta.set_compression(static_cast<uint32_t>(c.compression));
  return meta;
}
namespace {

void PutLe(uint8_t* p, uint64_t v, int n) {
  for (int i = 0; i < n; ++i) p[i] = static_cast<uint8_t>(v >> (8 * i));
}

constexpr char kExt[] = ".lfm";

int64_t MtimeNs(const struct stat& st) { return int64_t{st.st_mtim.tv_sec} * 1000000000 + st.st_mtim.tv_nsec; }

}  // namespace

namespace {

std::atomic<bool> g_leases_enabled{false};
std::mutex g_leases_mu;
std::vector<std::weak_ptr<FileLease>>* g_leases = new std::vector<std::weak_ptr<FileLease>>();  // guarded

std::shared_ptr<FileLease> TakeLease(int fd) {
  if (!g_leases_enabled.load()) return nullptr;
  auto lease = std::make_shared<FileLease>(fd);
  // Registered before anything is verified, so a break that comes during the
  // verification is seen (BreakLeases) and the writer is not kept waiting.
  std::lock_guard<std::mutex> lock(g_leases_mu);
  std::erase_if(*g_leases, [](const std::weak_ptr<FileLease>& w) { return w.expired(); });
  g_leases->push_back(lease);
  return lease;
}

}  // namespace

FileLease::FileLease(int fd) : fd_(fd) {
  held_ = ::fcntl(fd_, F_SETLEASE, F_RDLCK) == 0;
  if (!held_) {
    broken_ = true;
    released_ = true;
  }
}

FileLease::~FileLease() {
  if (held_ && !released_.exchange(true)) (void)::fcntl(fd_, F_SETLEASE, F_UNLCK);
}

bool FileLease::BeginMapped() {
  if (broken_.load()) return false;
  in_flight_.fetch_add(1);
  if (broken_.load()) {
    EndMapped();
    return false;
  }
  return true;
}

void FileLease::EndMapped() {
  if (in_flight_.fetch_sub(1) == 1) MaybeRelease();
}

void FileLease::Break() {
  broken_.store(true);
  MaybeRelease();
}

bool FileLease::BreakPending() const {
  return held_ && !broken_.load() && ::fcntl(fd_, F_GETLEASE) != F_RDLCK;
}

void FileLease::MaybeRelease() {
  // Whoever sees the lease broken with nothing in flight releases it (once).
  if (broken_.load() && in_flight_.load() == 0 && !released_.exchange(true)) {
    (void)::fcntl(fd_, F_SETLEASE, F_UNLCK);
  }
}

void EnableModelLeases(bool on) { g_leases_enabled.store(on); }

void BreakLeases() {
  std::vector<std::shared_ptr<FileLease>> live;
  {
    std::lock_guard<std::mutex> lock(g_leases_mu);
    for (const auto& w : *g_leases) {
      if (auto l = w.lock()) live.push_back(std::move(l));
    }
  }
  for (const auto& l : live) {
    if (l->BreakPending()) {
      l->Break();
      log::Info("model_lease_broken", {{"serving", "read and CRC-checked per chunk from now on"}});
    }
  }
}

Model::~Model() {
  lease.reset();  // released before its descriptor closes
  if (fd >= 0) ::close(fd);
}

Status ReadStoredChunk(const Model& m, uint32_t index, std::string* out) {
  const codec::ChunkInfo& c = m.reader.chunks()[index];
  const size_t at = out->size();
  out->resize(at + c.stored_size);
  char* p = out->data() + at;
  size_t got = 0;
  while (got < c.stored_size) {
    ssize_t n = ::pread(m.fd, p + got, c.stored_size - got, static_cast<off_t>(c.offset + got));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      out->resize(at);
      return Status::Corruption("model '" + m.name + "' chunk " + std::to_string(index) + ": " +
                                (n < 0 ? std::string("read failed: ") + std::strerror(errno)
                                       : "the file " + m.path + " was truncated since it was verified"));
    }
    got += static_cast<size_t>(n);
  }
  if (Crc32c(p, c.stored_size) != c.crc32c) {
    out->resize(at);
    return Status::Corruption("model '" + m.name + "' chunk " + std::to_string(index) + ": the file " + m.path +
                              " was changed in place since it was verified (checksum mismatch)");
  }
  return Status::Ok();
}

bool StillIntact(const Model& m) {
  struct stat st;
  if (m.fd < 0 || ::fstat(m.fd, &st) != 0) return false;
  if (static_cast<uint64_t>(st.st_size) != m.file_size) return false;
  if (MtimeNs(st) == m.mtime_ns) return true;
  // Written to but the same size: intact only if every byte served still verifies.
  std::vector<uint8_t> head(m.header.size());
  std::span<const uint8_t> h = m.reader.header_message();
  const off_t head_at = h.data() - m.reader.file_bytes().data();
  if (::pread(m.fd, head.data(), head.size(), head_at) != static_cast<ssize_t>(head.size()) || head != m.header) {
    return false;
  }
  std::string buf;
  for (uint32_t i = 0; i < m.reader.chunks().size(); ++i) {
    buf.clear();
    if (!ReadStoredChunk(m, i, &buf).ok()) return false;
  }
  return true;
}

uint64_t ModelFingerprint(const codec::ModelReader& r) {
  std::span<const uint8_t> h = r.header_message();
  uint32_t crc = Crc32c(h.data(), h.size());
  uint64_t data = 0;
  for (const codec::ChunkInfo& c : r.chunks()) {
    uint8_t e[33];
    PutLe(e, c.index, 4);
    PutLe(e + 4, c.level, 4);
    PutLe(e + 8, c.key, 8);
    PutLe(e + 16, c.stored_size, 4);
    PutLe(e + 20, c.raw_size, 4);
    PutLe(e + 24, c.crc32c, 4);
    PutLe(e + 28, static_cast<uint8_t>(c.compression), 1);
    PutLe(e + 29, static_cast<uint32_t>(r.kind()), 4);
    crc = Crc32c(e, sizeof e, crc);
    data += c.stored_size;
  }
  uint8_t tail[16];
  PutLe(tail, r.chunks().size(), 8);
  PutLe(tail + 8, data, 8);
  uint32_t low = Crc32c(tail, sizeof tail);
  return (uint64_t{crc} << 32) | low;
}

StatusOr<std::shared_ptr<const Model>> LoadModel(const std::string& path, const std::string& name) {
  // The descriptor first, the map second, then check both are the same inode
  // (a rename in between would map one file and read another).
  int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Status::IOError(path + ": cannot open: " + std::strerror(errno));
  // The lease before the stat and the verification: a write after this point
  // is seen (and waits for lfserve).
  std::shared_ptr<FileLease> lease = TakeLease(fd);
  auto fail = [&](Status s) {
    lease.reset();  // released before its descriptor closes
    ::close(fd);
    return s;
  };
  struct stat st;
  if (::fstat(fd, &st) != 0) return fail(Status::IOError(path + ": cannot stat: " + std::strerror(errno)));
  StatusOr<codec::ModelReader> opened = codec::ModelReader::Open(path);
  struct stat now;
  if (opened.ok() && (::stat(path.c_str(), &now) != 0 || now.st_ino != st.st_ino || now.st_dev != st.st_dev)) {
    opened = Status::Unavailable(path + ": the file was replaced while it was being opened; reload again");
  }
  if (opened.ok()) {
    Status v = opened->VerifyAll();
    if (!v.ok()) opened = v;
  }
  if (!opened.ok()) return fail(opened.status());
  auto m = std::make_shared<Model>(name, path, std::move(*opened));
  m->fd = fd;
  m->lease = std::move(lease);
  m->file_size = st.st_size;
  m->device = st.st_dev;
  m->inode = st.st_ino;
  m->mtime_ns = MtimeNs(st);
  if (m->reader.file_bytes().size() != m->file_size) {
    return Status::Unavailable(path + ": the file changed size while it was being opened; reload again");
  }
  m->header.assign(m->reader.header_message().begin(), m->reader.header_message().end());
  m->header_deferred_at = DeferredHeaderOffset(static_cast<uint32_t>(m->reader.kind()), m->header);
  const auto& chunks = m->reader.chunks();
  uint32_t levels = chunks.empty() ? 1 : chunks.back().level + 1;
  m->chunks_per_level.assign(levels, 0);
  for (const codec::ChunkInfo& c : chunks) m->chunks_per_level[c.level]++;
  m->level_begin.assign(levels + 1, 0);
  for (uint32_t l = 0; l < levels; ++l) m->level_begin[l + 1] = m->level_begin[l] + m->chunks_per_level[l];
  m->fingerprint = ModelFingerprint(m->reader);
  m->priority = MakeViewPriority(m->reader);
  proto::CatalogEntry& e = m->entry;
  e.set_name(name);
  e.set_kind(static_cast<proto::ModelKind>(static_cast<uint32_t>(m->reader.kind())));
  e.set_max_level(levels - 1);
  e.set_chunk_count(static_cast<uint32_t>(chunks.size()));
  e.set_file_bytes(m->reader.file_bytes().size());
  e.set_fingerprint(m->fingerprint);
  for (uint32_t n : m->chunks_per_level) e.add_chunks_per_level(n);
  {
    proto::StreamStart start;
    start.set_stream_id(UINT32_MAX);
    start.set_model(name);
    start.set_kind(e.kind());
    start.set_fingerprint(m->fingerprint);
    start.set_chunk_count(static_cast<uint32_t>(chunks.size()));
    for (uint32_t n : m->chunks_per_level) start.add_chunks_per_level(n);
    start.set_max_level(levels - 1);
    start.set_chunks_to_send(static_cast<uint32_t>(chunks.size()));
    std::string head, tail;
    AppendStreamStartFrame(start, m->reader.header_message(), &head, &tail);
    m->max_frame_bytes = head.size() + m->reader.header_message().size() + tail.size();
    std::string chunk_head;
    for (const codec::ChunkInfo& c : chunks) {
      const proto::Chunk meta = ChunkFrameMeta(c, UINT32_MAX);
      chunk_head.clear();
      proto::AppendChunkFrameHeader(meta, c.stored_size, &chunk_head);
      m->max_frame_bytes = std::max<uint64_t>(m->max_frame_bytes, chunk_head.size() + c.stored_size);
    }
  }
  return std::shared_ptr<const Model>(std::move(m));
}

Status ModelStore::Reload() {
  std::lock_guard<std::mutex> reload_lock(reload_mu_);
  DIR* d = ::opendir(dir_.c_str());
  if (!d) return Status::IOError(dir_ + ": cannot list the models directory: " + std::strerror(errno));
  std::vector<std::string> files;
  while (dirent* ent = ::readdir(d)) {
    std::string f = ent->d_name;
    if (f.size() > sizeof(kExt) - 1 && f.compare(f.size() - (sizeof(kExt) - 1), std::string::npos, kExt) == 0 &&
        f[0] != '.') {
      files.push_back(f);
    }
  }
  ::closedir(d);
  std::sort(files.begin(), files.end());

  std::shared_ptr<const Catalog> old = snapshot();
  auto next = std::make_shared<Catalog>();
  for (const std::string& f : files) {
    std::string path = dir_ + "/" + f;
    std::string name = f.substr(0, f.size() - (sizeof(kExt) - 1));
    struct stat st;
    if (::stat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) continue;
    std::shared_ptr<const Model> served;  // the version the old catalog serves, if any
    if (old) {
      auto it = old->models.find(name);
      if (it != old->models.end()) {
        served = it->second;
        const Model& m = *it->second;
        if (m.file_size == static_cast<uint64_t>(st.st_size) && m.inode == st.st_ino && m.device == st.st_dev &&
            m.mtime_ns == MtimeNs(st)) {
          next->models[name] = it->second;
          continue;
        }
      }
    }
    StatusOr<std::shared_ptr<const Model>> m = LoadModel(path, name);
    if (!m.ok()) {
      if (served && StillIntact(*served)) {
        // The replacement is damaged: keep serving the last good version.
        log::Error("model_kept", {{"file", path}, {"error", m.status().ToString()},
                                  {"serving", "the last good version"}});
        next->skipped.push_back(path + ": " + m.status().ToString() + " (the last good version is still served)");
        next->models[name] = served;
        continue;
      }
      log::Error("model_skipped", {{"file", path}, {"error", m.status().ToString()}});
      next->skipped.push_back(path + ": " + m.status().ToString());
      continue;
    }
    log::Info("model_loaded", {{"name", name},
                               {"kind", (*m)->reader.kind() == codec::ModelKind::kTwoSphere ? "2sp" : "spp"},
                               {"levels", (*m)->levels()},
                               {"chunks", (*m)->reader.chunks().size()},
                               {"bytes", (*m)->reader.file_bytes().size()},
                               {"view_priority", (*m)->priority != nullptr},
                               {"zero_copy", (*m)->lease && (*m)->lease->held() && !(*m)->lease->broken()}});
    next->models[name] = *std::move(m);
  }
  for (const auto& [name, m] : next->models) {
    *next->message.add_models() = m->entry;
    next->max_frame_bytes = std::max(next->max_frame_bytes, m->max_frame_bytes);
  }
  {
    proto::ServerMessage cat;
    *cat.mutable_catalog() = next->message;
    next->catalog_frame_bytes = cat.ByteSizeLong() + 5;
    next->max_frame_bytes = std::max(next->max_frame_bytes, next->catalog_frame_bytes);
  }
  log::Info("catalog_loaded", {{"dir", dir_}, {"models", next->models.size()}, {"skipped", next->skipped.size()}});
  std::lock_guard<std::mutex> lock(mu_);
  catalog_ = std::move(next);
  return Status::Ok();
}

std::shared_ptr<const Catalog> ModelStore::snapshot() const {
  std::lock_guard<std::mutex> lock(mu_);
  return catalog_;
}

}  // namespace lf::serve
