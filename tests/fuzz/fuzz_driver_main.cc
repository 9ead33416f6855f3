// The fuzz targets without libFuzzer (every build, registered with ctest): runs
// the target over its seed corpus (valid inputs made by the real encoders),
// the regression inputs under tests/fuzz/corpus/<target>/ (inputs that once
// crashed a decoder), and a fixed number of deterministic mutations of each
// seed: bit flips, truncations, byte insertions and deletions, and 1/2/4/8-byte
// little-endian fields (and varints) overwritten with 0, 2^31, 2^32 - 1 and
// 2^64 - 1. A crash, a sanitizer report or a failed invariant is the failure.
//
//   fuzz_x_driver [--mutations N] [--seed S] [--corpus DIR] [--write-corpus DIR] [FILE|DIR ...]
//
// --corpus DIR runs every file in DIR if DIR exists (the regression corpus).
// FILE/DIR arguments are run as extra inputs (regression corpora, or a crash
// file from libFuzzer to reproduce under gcc). --write-corpus writes the seed
// corpus to DIR (seed_000 ...) and exits, so that `fuzz_x DIR` can start from it.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "tests/fuzz/fuzz_util.h"

namespace {

using lf::fuzz::Bytes;

struct Rng {  // splitmix64: deterministic on every platform
  uint64_t s;
  uint64_t Next() {
    uint64_t z = (s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  }
  size_t Below(size_t n) { return n == 0 ? 0 : static_cast<size_t>(Next() % n); }
};

constexpr uint64_t kSpecial[] = {0, uint64_t{1} << 31, 0xFFFFFFFFull, ~uint64_t{0}, 1, 0x7FFFFFFF};

Bytes Mutate(const Bytes& in, Rng& rng) {
  Bytes b = in;
  const int steps = 1 + static_cast<int>(rng.Below(3));
  for (int k = 0; k < steps; ++k) {
    switch (rng.Below(7)) {
      case 0:  // bit flip
        if (!b.empty()) b[rng.Below(b.size())] ^= static_cast<uint8_t>(1u << rng.Below(8));
        break;
      case 1:  // truncation
        b.resize(rng.Below(b.size() + 1));
        break;
      case 2: {  // byte insertion
        size_t at = rng.Below(b.size() + 1);
        b.insert(b.begin() + static_cast<long>(at), static_cast<uint8_t>(rng.Next()));
        break;
      }
      case 3:  // byte deletion
        if (!b.empty()) b.erase(b.begin() + static_cast<long>(rng.Below(b.size())));
        break;
      case 4: {  // little-endian length field set to a special value
        static constexpr size_t kWidths[] = {1, 2, 4, 8};
        size_t w = kWidths[rng.Below(4)];
        if (b.size() < w) break;
        size_t at = rng.Below(b.size() - w + 1);
        uint64_t v = kSpecial[rng.Below(std::size(kSpecial))];
        for (size_t i = 0; i < w; ++i) b[at + i] = static_cast<uint8_t>(v >> (8 * i));
        break;
      }
      case 5: {  // a varint (protobuf lengths) replaced by a special value
        if (b.empty()) break;
        size_t at = rng.Below(b.size());
        size_t end = at;
        while (end < b.size() && end - at < 10 && (b[end] & 0x80)) ++end;
        if (end < b.size()) ++end;
        uint64_t v = kSpecial[rng.Below(std::size(kSpecial))];
        Bytes var;
        do {
          uint8_t c = v & 0x7F;
          v >>= 7;
          var.push_back(static_cast<uint8_t>(c | (v ? 0x80 : 0)));
        } while (v);
        b.erase(b.begin() + static_cast<long>(at), b.begin() + static_cast<long>(end));
        b.insert(b.begin() + static_cast<long>(at), var.begin(), var.end());
        break;
      }
      case 6:  // random byte
        if (!b.empty()) b[rng.Below(b.size())] = static_cast<uint8_t>(rng.Next());
        break;
    }
  }
  return b;
}

bool ReadFile(const std::filesystem::path& p, Bytes* out) {
  std::ifstream f(p, std::ios::binary);
  if (!f) return false;
  out->assign(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
  return true;
}

int RunOne(const Bytes& b) { return LLVMFuzzerTestOneInput(b.empty() ? nullptr : b.data(), b.size()); }

}  // namespace

int main(int argc, char** argv) {
  long mutations = 300;
  uint64_t seed = 1;
  std::string write_dir;
  std::vector<std::string> extra;
  for (int i = 1; i < argc; ++i) {
    std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s needs a value\n", a.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    if (a == "--help" || a == "-h") {
      std::printf("usage: %s [--mutations N] [--seed S] [--corpus DIR] [--write-corpus DIR] [FILE|DIR ...]\n", argv[0]);
      return 0;
    } else if (a == "--mutations") {
      mutations = std::strtol(value().c_str(), nullptr, 10);
    } else if (a == "--seed") {
      seed = std::strtoull(value().c_str(), nullptr, 10);
    } else if (a == "--corpus") {
      std::string d = value();
      if (std::filesystem::is_directory(d)) extra.push_back(d);
    } else if (a == "--write-corpus") {
      write_dir = value();
    } else if (!a.empty() && a[0] == '-') {
      std::fprintf(stderr, "unknown flag %s (see --help)\n", a.c_str());
      return 2;
    } else {
      extra.push_back(a);
    }
  }
  auto t0 = std::chrono::steady_clock::now();
  std::vector<Bytes> seeds = lf::fuzz::Seeds();
  if (!write_dir.empty()) {
    std::filesystem::create_directories(write_dir);
    for (size_t i = 0; i < seeds.size(); ++i) {
      char name[32];
      std::snprintf(name, sizeof name, "seed_%03zu", i);
      std::ofstream f(std::filesystem::path(write_dir) / name, std::ios::binary);
      f.write(reinterpret_cast<const char*>(seeds[i].data()), static_cast<std::streamsize>(seeds[i].size()));
      if (!f) {
        std::fprintf(stderr, "cannot write %s/%s\n", write_dir.c_str(), name);
        return 1;
      }
    }
    std::printf("wrote %zu seeds to %s\n", seeds.size(), write_dir.c_str());
    return 0;
  }
  if (seeds.empty()) {
    std::fprintf(stderr, "no seeds\n");
    return 1;
  }
  uint64_t runs = 0;
  for (const Bytes& s : seeds) RunOne(s), ++runs;
  size_t files = 0;
  for (const std::string& e : extra) {
    std::vector<std::filesystem::path> paths;
    if (std::filesystem::is_directory(e)) {
      for (const auto& d : std::filesystem::directory_iterator(e))
        if (d.is_regular_file()) paths.push_back(d.path());
      std::sort(paths.begin(), paths.end());
    } else {
      paths.push_back(e);
    }
    for (const auto& p : paths) {
      Bytes b;
      if (!ReadFile(p, &b)) {
        std::fprintf(stderr, "cannot read %s\n", p.c_str());
        return 1;
      }
      RunOne(b), ++runs, ++files;
    }
  }
  Rng rng{seed};
  for (const Bytes& s : seeds)
    for (long m = 0; m < mutations; ++m) RunOne(Mutate(s, rng)), ++runs;
  double sec = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%zu seeds, %zu files, %ld mutations per seed: %llu runs in %.2f s, no failure\n", seeds.size(),
              files, mutations, static_cast<unsigned long long>(runs), sec);
  return 0;
}
