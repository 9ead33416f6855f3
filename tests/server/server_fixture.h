// The fixture of the tests that run a real lfserve (tests/server): start it on
// a free loopback port, connect to it, read its Error frames, stream a model
// through it whole.
#pragma once

#include <chrono>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "client/lib/connection.h"
#include "client/lib/stream_client.h"
#include "tests/server/test_support.h"

namespace lf::testing {

// The models a test suite serves: a temporary directory and the synthetic
// SPP models written into it (a suite makes one in SetUpTestSuite and deletes
// it in TearDownTestSuite).
struct SuiteModels {
  explicit SuiteModels(const std::string& dir_prefix) : dir(MakeTempDir(dir_prefix)) {}
  // WriteSppModel into dir; the model lives as long as this.
  const SyntheticModel& AddSpp(const std::string& name, int levels, size_t bytes_per_chunk) {
    return models.emplace_back(WriteSppModel(dir, name, levels, bytes_per_chunk));
  }
  std::string dir;
  std::deque<SyntheticModel> models;
};

class LfserveTest : public ::testing::Test {
 protected:
  // lfserve ARGS... (ServerProcess::Start); a failure fails the test.
  void StartServer(const std::vector<std::string>& args) {
    auto s = ServerProcess::Start(args);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    server_ = std::move(*s);
  }
  // lfserve --models DIR EXTRA...
  void StartServing(const std::string& dir, const std::vector<std::string>& extra) {
    std::vector<std::string> args = {"--models", dir};
    args.insert(args.end(), extra.begin(), extra.end());
    StartServer(args);
  }
  client::ConnectOptions Co() const {
    client::ConnectOptions o;
    o.port = server_->port();
    return o;
  }
  std::unique_ptr<client::Connection> Open(const client::ConnectOptions& o) {
    auto c = client::Connection::Open(o);
    EXPECT_TRUE(c.ok()) << c.status().ToString();
    return c.ok() ? std::move(*c) : nullptr;
  }
  std::unique_ptr<client::Connection> Open() { return Open(Co()); }

  // "CODE: text [fatal]" of the next Error (other messages are skipped);
  // "closed: ..." when the connection ends first, "timeout" after timeout_ms.
  static std::string NextError(client::Connection& c, int timeout_ms) {
    auto deadline = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
    for (;;) {
      int left = static_cast<int>(
          std::chrono::duration_cast<std::chrono::milliseconds>(deadline - std::chrono::steady_clock::now()).count());
      if (left <= 0) return "timeout";
      auto m = c.Receive(left);
      if (!m.ok()) return "closed: " + m.status().ToString();
      if (!m->has_value()) return "timeout";
      if ((*m)->has_error()) {
        const proto::Error& e = (*m)->error();
        return proto::ErrorCode_Name(e.code()) + ": " + e.message() + (e.fatal() ? " [fatal]" : "");
      }
    }
  }

  // Streams `model` whole with a StreamClient; the assembled file must be
  // `bytes`. Returns the client's stats through *stats when given.
  void ExpectWholeStream(const std::string& model, const std::vector<uint8_t>& bytes, int timeout_ms,
                         client::StreamStats* stats = nullptr) {
    client::StreamOptions o;
    o.connect = Co();
    o.model = model;
    client::StreamClient c(o);
    ASSERT_TRUE(c.Start().ok());
    Status s = c.Wait(timeout_ms);
    ASSERT_TRUE(s.ok()) << s.ToString();
    auto file = c.model()->AssembleFile();
    ASSERT_TRUE(file.ok());
    EXPECT_TRUE(*file == bytes);
    if (stats) *stats = c.stats();
  }

  std::unique_ptr<ServerProcess> server_;
};

// LfserveTest of a suite that serves the SuiteModels models_, made before the
// suite's first test and deleted after its last: Suite::kModelsDirPrefix names
// the directory, Suite::AddModels(SuiteModels&) writes the models.
template <class Suite>
class LfserveModelsTest : public LfserveTest {
 protected:
  static void SetUpTestSuite() {
    models_ = new SuiteModels(Suite::kModelsDirPrefix);
    Suite::AddModels(*models_);
  }
  static void TearDownTestSuite() {
    delete models_;
    models_ = nullptr;
  }
  static inline SuiteModels* models_ = nullptr;
};

}  // namespace lf::testing
