// Files: whole-file reads, atomic writes (temporary file, fsync, rename) and
// read-only memory maps. Every error names the path and the OS's reason.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "common/util/status.h"

namespace lf {

StatusOr<std::vector<uint8_t>> ReadFileBytes(const std::string& path);

// Writes `bytes` to `path` so that `path` either keeps its old content or holds
// all of the new one: writes `path.tmp.<pid>`, fsyncs it, renames it over `path`
// and fsyncs the directory. On failure the temporary file is removed.
Status WriteFileAtomic(const std::string& path, std::span<const uint8_t> bytes);

// An atomic writer for content produced piece by piece.
class AtomicFileWriter {
 public:
  AtomicFileWriter() = default;
  ~AtomicFileWriter();  // abandons (removes the temporary) unless Commit() succeeded
  AtomicFileWriter(const AtomicFileWriter&) = delete;
  AtomicFileWriter& operator=(const AtomicFileWriter&) = delete;

  Status Open(const std::string& path);
  Status Append(const void* data, size_t size);
  Status Append(std::span<const uint8_t> b) { return Append(b.data(), b.size()); }
  uint64_t bytes_written() const { return written_; }
  Status Commit();  // fsync, close, rename, fsync directory
  void Abandon();

 private:
  std::string path_, tmp_;
  int fd_ = -1;
  uint64_t written_ = 0;
};

// A read-only memory map of a whole file. Movable, not copyable.
class MappedFile {
 public:
  MappedFile() = default;
  ~MappedFile();
  MappedFile(MappedFile&& o) noexcept;
  MappedFile& operator=(MappedFile&& o) noexcept;
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  static StatusOr<MappedFile> Open(const std::string& path);
  std::span<const uint8_t> bytes() const { return {data_, size_}; }
  const uint8_t* data() const { return data_; }
  size_t size() const { return size_; }
  const std::string& path() const { return path_; }

 private:
  const uint8_t* data_ = nullptr;
  size_t size_ = 0;
  std::string path_;
};

}  // namespace lf
