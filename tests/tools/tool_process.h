// Test helpers for tests/tools: run a binary and capture its output, start a
// long-running server and read the address it prints, write a small synthetic
// model file. POSIX only.
#pragma once

#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "common/codec/model_file.h"

namespace lf::testing {

struct RunResult {
  int exit_code = -1;
  std::string out, err;
};

inline std::string Slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

inline std::string TempDir(const std::string& tag) {
  std::string t = ::testing::TempDir() + "/" + tag + "." + std::to_string(::getpid());
  std::string cmd = "rm -rf '" + t + "' && mkdir -p '" + t + "'";
  if (std::system(cmd.c_str()) != 0) return "";
  return t;
}

// Runs argv[0] with argv; stdout and stderr go to files under `dir`.
inline RunResult RunProgram(const std::vector<std::string>& argv, const std::string& dir) {
  static int counter = 0;
  std::string base = dir + "/run" + std::to_string(++counter);
  pid_t pid = ::fork();
  if (pid == 0) {
    std::freopen((base + ".out").c_str(), "w", stdout);
    std::freopen((base + ".err").c_str(), "w", stderr);
    std::vector<char*> a;
    for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
    a.push_back(nullptr);
    ::execv(a[0], a.data());
    std::perror("execv");
    ::_exit(127);
  }
  RunResult r;
  int st = 0;
  ::waitpid(pid, &st, 0);
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  r.out = Slurp(base + ".out");
  r.err = Slurp(base + ".err");
  return r;
}

// A child process whose stdout we read line by line (lfserve prints
// "metrics on HOST:PORT" and "listening on HOST:PORT").
class Server {
 public:
  ~Server() { Stop(); }
  bool Start(const std::vector<std::string>& argv, const std::string& dir) {
    int fds[2];
    if (::pipe(fds) != 0) return false;
    pid_ = ::fork();
    if (pid_ == 0) {
      ::dup2(fds[1], 1);
      ::close(fds[0]);
      ::close(fds[1]);
      std::freopen((dir + "/server.err").c_str(), "w", stderr);
      std::vector<char*> a;
      for (const auto& s : argv) a.push_back(const_cast<char*>(s.c_str()));
      a.push_back(nullptr);
      ::execv(a[0], a.data());
      ::_exit(127);
    }
    ::close(fds[1]);
    out_ = ::fdopen(fds[0], "r");
    char line[512];
    while (std::fgets(line, sizeof line, out_)) {
      std::string l(line);
      while (!l.empty() && (l.back() == '\n' || l.back() == '\r')) l.pop_back();
      if (l.rfind("metrics on ", 0) == 0) metrics_ = l.substr(11);
      if (l.rfind("listening on ", 0) == 0) {
        address_ = l.substr(13);
        return true;
      }
    }
    return false;
  }
  void Stop() {
    if (pid_ > 0) {
      ::kill(pid_, SIGTERM);
      int st;
      ::waitpid(pid_, &st, 0);
      pid_ = -1;
    }
    if (out_) {
      std::fclose(out_);
      out_ = nullptr;
    }
  }
  const std::string& address() const { return address_; }
  const std::string& metrics() const { return metrics_; }
  pid_t pid() const { return pid_; }

 private:
  pid_t pid_ = -1;
  FILE* out_ = nullptr;
  std::string address_, metrics_;
};

// A 2SP-kind container with `levels` levels of `per_level` chunks of pseudo-random
// bytes each: enough for the server to stream (it checks the container, not the
// payload's meaning). Returns the number of chunks. codebook_bytes > 0: the
// header ends in a codebook of that many bytes (as lfbuild's 2SP models do).
inline int WriteSyntheticModel(const std::string& path, int levels, int per_level, size_t bytes_per_chunk,
                               size_t codebook_bytes = 0) {
  codec::ModelWriter w(codec::ModelKind::kTwoSphere);
  uint32_t x = 12345;
  int n = 0;
  for (int l = 0; l < levels; ++l) {
    for (int c = 0; c < per_level; ++c) {
      std::vector<uint8_t> raw(bytes_per_chunk);
      for (auto& b : raw) {
        x = x * 1664525u + 1013904223u;
        b = static_cast<uint8_t>((x >> 24) & 0x3F);  // compressible a little
      }
      if (!w.AddChunk(static_cast<uint32_t>(l), static_cast<uint64_t>(c), raw).ok()) return -1;
      ++n;
    }
  }
  codec::ModelHeader h;
  h.set_kind(lf::model::MODEL_KIND_TWO_SPHERE);
  h.set_name("synthetic");
  h.set_max_level(static_cast<uint32_t>(levels - 1));
  for (int l = 0; l < levels; ++l) h.add_nodes_per_level(static_cast<uint64_t>(per_level));
  if (codebook_bytes > 0) {
    auto* cb = h.add_codebooks();
    cb->set_name("2sp_block_rgb_residual");
    cb->set_dimension(1);
    cb->set_count(static_cast<uint32_t>(codebook_bytes));
    std::string data(codebook_bytes, '\0');
    for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<char>(i * 7 + 3);
    cb->set_data(data);
  }
  std::string hb = h.SerializeAsString();
  auto s = w.Finish(path, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(hb.data()), hb.size()));
  return s.ok() ? n : -1;
}

}  // namespace lf::testing
