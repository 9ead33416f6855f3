// The models directory: every `*.lfm` file is opened through a memory map,
// fully verified (all checksums) and served under its file name without
// ".lfm". Damaged files are skipped with a logged error naming them. A reload
// (SIGHUP) builds a new catalog and swaps it in; sessions keep the snapshot
// (and therefore the file) they subscribed with until they end. A file that
// changed and no longer verifies does not replace the version already
// served: the catalog keeps that one as long as its own bytes still verify
// (a file replaced by rename keeps its old inode alive; one overwritten in
// place does not), and logs `model_kept`.
//
// Zero copy while the kernel guards the file: with leases enabled (the
// server, which handles SIGIO), each model takes a read lease (F_SETLEASE
// F_RDLCK) on its descriptor before it is verified. Anyone who then opens the
// file for writing or truncates it blocks in the kernel until the lease is
// released, and lfserve gets SIGIO. While the lease holds, sessions send
// chunks straight from the memory map (no copy, no checksum). On the break
// the model stops serving from the map for good, the lease is released once
// no write from the map is in flight, and from then on sessions read each
// chunk with pread() and check its CRC-32C before sending it: a file truncated
// or overwritten in place never sends other bytes or faults; the first chunk
// that no longer reads back as verified ends the stream with
// ERROR_MODEL_CHANGED (ReadStoredChunk). Files the lease cannot be taken on
// (another owner, a file system without leases, open for writing elsewhere)
// are served the checked way from the start.
//
// Names come only from directory entries; nothing from the wire is ever a path:
// sessions look names up in the snapshot's map.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "common/codec/model_file.h"
#include "common/util/status.h"
#include "protocol/lfproto.pb.h"
#include "server/lfserve/view_priority.h"

namespace lf::serve {

// The Chunk message of a stored chunk, every field but data (the frame's tail
// is the stored bytes): what the session sends and what the catalog measures.
proto::Chunk ChunkFrameMeta(const codec::ChunkInfo& c, uint32_t stream_id);

// A read lease on a model's descriptor and the writes from its map in flight.
// Thread-safe.
class FileLease {
 public:
  // Takes a read lease on `fd` (not owned). held() says whether it was granted.
  explicit FileLease(int fd);
  ~FileLease();
  FileLease(const FileLease&) = delete;
  FileLease& operator=(const FileLease&) = delete;

  // A write from the map may start: false once the lease was broken (or never
  // held); then the caller reads and checks chunks instead. Every true is
  // paired with EndMapped() once the write is done.
  bool BeginMapped();
  void EndMapped();
  // The kernel asked for the lease back (or the server wants it gone): no new
  // mapped writes; released once none is in flight.
  void Break();
  // Whether the kernel is breaking the lease (F_GETLEASE no longer F_RDLCK).
  bool BreakPending() const;
  bool held() const { return held_; }
  bool broken() const { return broken_.load(); }

 private:
  void MaybeRelease();
  int fd_;
  bool held_ = false;
  std::atomic<bool> broken_{false}, released_{false};
  std::atomic<int64_t> in_flight_{0};
};

// Leases are taken only once this was called (SIGIO must be handled first:
// its default action ends the process). BreakLeases() checks every live lease
// and breaks those the kernel is recalling; the server calls it on SIGIO.
void EnableModelLeases(bool on = true);  // off: models loaded later take none
void BreakLeases();

struct Model {
  Model(std::string name_, std::string path_, codec::ModelReader reader_)
      : name(std::move(name_)), path(std::move(path_)), reader(std::move(reader_)) {}
  ~Model();
  Model(const Model&) = delete;
  Model& operator=(const Model&) = delete;

  std::string name;  // catalog name
  std::string path;
  codec::ModelReader reader;
  uint64_t fingerprint = 0;                // identifies the file's content for resume
  std::vector<uint32_t> chunks_per_level;  // levels 0 .. last chunk level (at least one entry)
  std::vector<uint32_t> level_begin;       // first chunk index of each level (size levels + 1)
  std::unique_ptr<ViewPriority> priority;  // may be null: file order
  proto::CatalogEntry entry;
  // The largest frame a stream of this model sends: its largest Chunk frame or
  // its StreamStart frame (both with the longest stream_id).
  uint64_t max_frame_bytes = 0;
  // Identity of the file on disk, to skip re-verifying unchanged files on reload.
  uint64_t file_size = 0, device = 0, inode = 0;
  int64_t mtime_ns = 0;
  int fd = -1;  // the verified file, open for pread (the same inode as the map)
  std::shared_ptr<FileLease> lease;  // null when leases are not enabled
  std::vector<uint8_t> header;  // a copy of the model header message (StreamStart)
  // Protocol 2: StreamStart carries header[0, header_deferred_at), a HeaderRest
  // the rest (DeferredHeaderOffset; header.size(): nothing deferred).
  size_t header_deferred_at = 0;

  uint32_t levels() const { return static_cast<uint32_t>(chunks_per_level.size()); }
};

struct Catalog {
  std::map<std::string, std::shared_ptr<const Model>> models;
  proto::Catalog message;  // what a CatalogRequest answers
  std::vector<std::string> skipped;  // files refused at load, with the reason
  // The largest frame a session may send with this catalog: every model's
  // max_frame_bytes, the Catalog frame, and 4,096 for every other message.
  // Welcome.max_server_frame_bytes announces it.
  uint64_t max_frame_bytes = 4096;
  uint64_t catalog_frame_bytes = 0;  // the Catalog frame alone
};

// The fingerprint: CRC-32C of the model header, then of every chunk table
// entry (index, level, key, stored size, raw size, CRC, compression), in the
// high 32 bits; the chunk count and data size in the low ones.
uint64_t ModelFingerprint(const codec::ModelReader& reader);

// Opens, verifies and indexes one file.
StatusOr<std::shared_ptr<const Model>> LoadModel(const std::string& path, const std::string& name);

// Reads stored chunk `index` of `m` from its file into `out` (appended) and
// checks it against the chunk table: its size and CRC-32C. Corruption naming
// the model and chunk when the file was truncated or changed since it was
// verified.
Status ReadStoredChunk(const Model& m, uint32_t index, std::string* out);

// Whether the file still holds the bytes the model was verified from: the
// open file's size and mtime are unchanged, or every chunk still verifies.
bool StillIntact(const Model& m);

class ModelStore {
 public:
  explicit ModelStore(std::string dir) : dir_(std::move(dir)) {}

  // Scans the directory; returns an error only if it cannot be listed.
  // Unchanged files (same size, inode and mtime) keep their loaded Model.
  Status Reload();
  std::shared_ptr<const Catalog> snapshot() const;
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_;
  mutable std::mutex mu_;
  std::shared_ptr<const Catalog> catalog_;  // guarded by mu_
  std::mutex reload_mu_;                    // one reload at a time
};

}  // namespace lf::serve
