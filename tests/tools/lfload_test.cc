// lfload: its decoders of outside data (chunk frames, Prometheus text, HTTP,
// /proc) on good, truncated and corrupted input, and the binary against a
// real lfserve: every stream completes, no errors, and its counts agree with
// the server's metrics.
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "client/lfload/chunk_peek.h"
#include "client/lfload/load_report.h"
#include "client/lfload/load_runner.h"
#include "client/lfload/server_probe.h"
#include "protocol/framing.h"
#include "protocol/lfproto.pb.h"
#include "tests/tools/tool_process.h"
#include "tests/util/loopback.h"

namespace lf::load {
namespace {

std::vector<uint8_t> ChunkFrame(const std::string& data, uint32_t index = 7, uint32_t level = 2) {
  proto::ServerMessage m;
  proto::Chunk* c = m.mutable_chunk();
  c->set_stream_id(1);
  c->set_index(index);
  c->set_level(level);
  c->set_key(0x123456789ULL);
  c->set_offset(4096);
  c->set_raw_size(static_cast<uint32_t>(data.size() * 2));
  c->set_crc32c(0xDEADBEEF);
  c->set_compression(1);
  c->set_data(data);
  std::string s = m.SerializeAsString();
  return std::vector<uint8_t>(s.begin(), s.end());
}

TEST(ChunkPeek, ReadsEveryFieldWithoutCopying) {
  std::vector<uint8_t> f = ChunkFrame("hello chunk");
  ASSERT_TRUE(IsChunkFrame(f));
  auto v = PeekChunk(f, proto::ServerLimits{});
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_EQ(v->stream_id, 1u);
  EXPECT_EQ(v->index, 7u);
  EXPECT_EQ(v->level, 2u);
  EXPECT_EQ(v->key, 0x123456789ULL);
  EXPECT_EQ(v->offset, 4096u);
  EXPECT_EQ(v->raw_size, 22u);
  EXPECT_EQ(v->crc32c, 0xDEADBEEFu);
  EXPECT_EQ(v->compression, 1u);
  EXPECT_EQ(std::string(v->data.begin(), v->data.end()), "hello chunk");
  EXPECT_GE(v->data.data(), f.data());
  EXPECT_LE(v->data.data() + v->data.size(), f.data() + f.size());
}

TEST(ChunkPeek, AgreesWithTheZeroCopyFrameHeader) {
  // The server's frames: AppendChunkFrameHeader(meta) + data.
  proto::Chunk meta;
  meta.set_stream_id(1);
  meta.set_index(3);
  meta.set_level(1);
  meta.set_raw_size(5);
  meta.set_crc32c(42);
  std::string wire;
  proto::AppendChunkFrameHeader(meta, 5, &wire);
  wire += "abcde";
  proto::FrameDecoder d(1 << 20);
  d.Append(std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(wire.data()), wire.size()));
  std::span<const uint8_t> frame;
  ASSERT_EQ(d.Next(&frame), proto::FrameDecoder::Result::kFrame);
  auto v = PeekChunk(frame, proto::ServerLimits{});
  ASSERT_TRUE(v.ok()) << v.status().ToString();
  EXPECT_EQ(v->index, 3u);
  EXPECT_EQ(v->crc32c, 42u);
  EXPECT_EQ(std::string(v->data.begin(), v->data.end()), "abcde");
}

TEST(ChunkPeek, EveryTruncationIsCorruption) {
  std::vector<uint8_t> f = ChunkFrame("0123456789");
  for (size_t n = 1; n < f.size(); ++n) {
    std::vector<uint8_t> t(f.begin(), f.begin() + static_cast<long>(n));
    auto v = PeekChunk(t, proto::ServerLimits{});
    ASSERT_FALSE(v.ok()) << "prefix of " << n << " bytes";
    EXPECT_EQ(v.status().code(), Status::Code::kCorruption) << v.status().ToString();
  }
}

TEST(ChunkPeek, ExactErrors) {
  std::vector<uint8_t> f = ChunkFrame("xyz");
  {  // the outer length says more than the frame holds
    std::vector<uint8_t> t = f;
    t[1] = static_cast<uint8_t>(t[1] + 1);
    EXPECT_EQ(PeekChunk(t, {}).status().ToString(),
              "Corruption: chunk frame: chunk message of " + std::to_string(t[1]) + " bytes is longer than the frame");
  }
  {  // bytes after the chunk in the envelope
    std::vector<uint8_t> t = f;
    t.push_back(0x08);
    t.push_back(0x01);
    EXPECT_EQ(PeekChunk(t, {}).status().ToString(), "Corruption: chunk frame: bytes after the chunk message in the envelope");
  }
  {  // wire type 3 (group start) in the chunk body
    std::vector<uint8_t> t = {0x22, 0x02, 0x0B, 0x00};
    EXPECT_EQ(PeekChunk(t, {}).status().ToString(), "Corruption: chunk frame: wire type 3 in field 1");
  }
  {  // index sent as fixed32 instead of a varint
    std::vector<uint8_t> t = {0x22, 0x05, 0x15, 0x01, 0x00, 0x00, 0x00};
    EXPECT_EQ(PeekChunk(t, {}).status().ToString(), "Corruption: chunk frame: field 2 has wire type 5");
  }
  {  // a varint longer than 64 bits
    std::vector<uint8_t> t = {0x22, 0x0B, 0x10, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0x7F};
    EXPECT_EQ(PeekChunk(t, {}).status().ToString(), "Corruption: chunk frame: truncated varint in field 2");
  }
  {  // index over 32 bits
    std::vector<uint8_t> t = {0x22, 0x06, 0x10, 0x80, 0x80, 0x80, 0x80, 0x10};
    EXPECT_EQ(PeekChunk(t, {}).status().ToString(), "Corruption: chunk frame: index does not fit 32 bits");
  }
  {  // field number 0
    std::vector<uint8_t> t = {0x22, 0x02, 0x00, 0x00};
    EXPECT_EQ(PeekChunk(t, {}).status().ToString(), "Corruption: chunk frame: field number 0");
  }
  {
    std::vector<uint8_t> t = {0x0A, 0x00};
    EXPECT_FALSE(IsChunkFrame(t));
    EXPECT_EQ(PeekChunk(t, {}).status().ToString(), "Corruption: chunk frame: not a chunk message");
  }
}

TEST(ChunkPeek, OversizedDataAndRawSizeAreRefused) {
  proto::ServerLimits lim;
  lim.max_chunk_bytes = 4;
  EXPECT_EQ(PeekChunk(ChunkFrame("12345"), lim).status().ToString(),
            "InvalidArgument: chunk.data of 5 bytes is over the limit of 4");
  EXPECT_EQ(PeekChunk(ChunkFrame("12"), lim).status().ToString(),  // raw_size = 4: fine
            "OK");
  EXPECT_EQ(PeekChunk(ChunkFrame("123"), lim).status().ToString(),  // raw_size = 6
            "InvalidArgument: chunk.raw_size 6 is over the limit of 4");
}

TEST(ChunkPeek, CorruptedBytesNeverCrash) {
  std::vector<uint8_t> f = ChunkFrame("some chunk payload bytes");
  uint32_t x = 99;
  for (int trial = 0; trial < 2000; ++trial) {
    std::vector<uint8_t> t = f;
    x = x * 1103515245u + 12345u;
    t[1 + (x >> 8) % (t.size() - 1)] ^= static_cast<uint8_t>(1u << ((x >> 4) % 8));
    auto v = PeekChunk(t, {});
    if (v.ok()) {
      EXPECT_LE(v->data.data() + v->data.size(), t.data() + t.size());
    } else {
      EXPECT_TRUE(v.status().code() == Status::Code::kCorruption || v.status().code() == Status::Code::kInvalidArgument);
    }
  }
}

TEST(Prometheus, ParsesNamesLabelsAndValues) {
  auto m = ParsePrometheusText(
      "# HELP lfserve_sessions_active x\n# TYPE lfserve_sessions_active gauge\n"
      "lfserve_sessions_active 12\n"
      "lfserve_errors_total{code=\"ERROR_LIMIT\"} 3\n"
      "weird_total{a=\"x}y\",b=\"q\\\"\"} 1.5e3 1700000000\n"
      "\n"
      "inf_gauge +Inf\n");
  ASSERT_TRUE(m.ok()) << m.status().ToString();
  EXPECT_EQ(m->at("lfserve_sessions_active"), 12);
  EXPECT_EQ(m->at("lfserve_errors_total{code=\"ERROR_LIMIT\"}"), 3);
  EXPECT_EQ(m->at("weird_total{a=\"x}y\",b=\"q\\\"\"}"), 1500);
  EXPECT_TRUE(std::isinf(m->at("inf_gauge")));
}

TEST(Prometheus, RefusesMalformedLinesNamingThem) {
  EXPECT_EQ(ParsePrometheusText("ok 1\n9bad 2\n").status().ToString(),
            "Corruption: metrics line 2: metric name expected: '9bad 2'");
  EXPECT_EQ(ParsePrometheusText("x{a=\"1\" 2\n").status().ToString(),
            "Corruption: metrics line 1: unterminated label set: 'x{a=\"1\" 2'");
  EXPECT_EQ(ParsePrometheusText("x\n").status().ToString(),
            "Corruption: metrics line 1: value expected after the name: 'x'");
  EXPECT_EQ(ParsePrometheusText("x abc\n").status().ToString(), "Corruption: metrics line 1: bad value: 'x abc'");
  EXPECT_EQ(ParsePrometheusText("x 1 2 3\n").status().ToString(), "Corruption: metrics line 1: too many fields: 'x 1 2 3'");
  EXPECT_EQ(ParsePrometheusText("x 1 zz\n").status().ToString(), "Corruption: metrics line 1: bad timestamp: 'x 1 zz'");
}

TEST(Http, Urls) {
  auto u = ParseHttpUrl("http://127.0.0.1:9464/metrics");
  ASSERT_TRUE(u.ok());
  EXPECT_EQ(u->host, "127.0.0.1");
  EXPECT_EQ(u->port, 9464);
  EXPECT_EQ(u->path, "/metrics");
  auto v = ParseHttpUrl("http://[::1]:80");
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(v->host, "::1");
  EXPECT_EQ(v->path, "/metrics");
  EXPECT_EQ(ParseHttpUrl("https://x/metrics").status().ToString(),
            "InvalidArgument: metrics URL 'https://x/metrics' must start with http:// (https is not supported)");
  EXPECT_EQ(ParseHttpUrl("http://x:0/").status().ToString(), "InvalidArgument: metrics URL 'http://x:0/': port must be 1..65535");
  EXPECT_EQ(ParseHttpUrl("http://:80/").status().ToString(), "InvalidArgument: metrics URL 'http://:80/' has no host");
  EXPECT_FALSE(ParseHttpUrl("http://x:80/a b").ok());
}

TEST(Http, Responses) {
  auto b = ParseHttpResponse("HTTP/1.1 200 OK\r\nContent-Length: 3\r\n\r\nabc");
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(*b, "abc");
  EXPECT_EQ(ParseHttpResponse("HTTP/1.1 404 Not Found\r\n\r\n").status().ToString(),
            "Unavailable: metrics endpoint answered '404 Not Found'");
  EXPECT_EQ(ParseHttpResponse("garbage").status().ToString(), "Corruption: HTTP response without a status line");
  EXPECT_EQ(ParseHttpResponse("SSH-2.0 hello\r\n").status().ToString(),
            "Corruption: not an HTTP/1.x status line: 'SSH-2.0 hello'");
  EXPECT_EQ(ParseHttpResponse("HTTP/1.1 200 OK\r\nX: y\r\n").status().ToString(),
            "Corruption: HTTP response headers never end");
}

TEST(ProcStat, ParsesCpuAndRss) {
  std::string stat = "1234 (lf serve) S 1 1234 1234 0 -1 4194560 100 0 0 0 250 150 0 0 20 0 3 0 100 1000 50";
  auto p = ParseProcStat(stat, "Name:\tlfserve\nVmHWM:\t  2048 kB\nVmRSS:\t  1024 kB\n", 100);
  ASSERT_TRUE(p.ok()) << p.status().ToString();
  EXPECT_DOUBLE_EQ(p->cpu_seconds, 4.0);
  EXPECT_EQ(p->rss_bytes, 1024u * 1024);
  EXPECT_EQ(p->hwm_bytes, 2048u * 1024);
  EXPECT_EQ(ParseProcStat("1234 lfserve S 1", "VmRSS: 1 kB\n", 100).status().ToString(),
            "Corruption: /proc stat: no ')' after the command name");
  EXPECT_EQ(ParseProcStat("1 (x) S 1 2", "VmRSS: 1 kB\n", 100).status().ToString(),
            "Corruption: /proc stat: only 3 fields after the name");
  EXPECT_EQ(ParseProcStat(stat, "Name: x\n", 100).status().ToString(), "Corruption: /proc status: no VmRSS line");
  auto self = ReadProcStat(::getpid());
  ASSERT_TRUE(self.ok()) << self.status().ToString();
  EXPECT_GT(self->rss_bytes, 0u);
  EXPECT_EQ(ReadProcStat(0x7ffffff0).status().code(), Status::Code::kNotFound);
}

TEST(Report, NearestRankPercentiles) {
  std::vector<double> v;
  for (int i = 1; i <= 100; ++i) v.push_back(i);
  v.push_back(-1);  // "not reached": ignored
  Percentiles p = ComputePercentiles(v);
  EXPECT_EQ(p.n, 100u);
  EXPECT_EQ(p.p50, 50);
  EXPECT_EQ(p.p95, 95);
  EXPECT_EQ(p.p99, 99);
  EXPECT_EQ(p.max, 100);
  EXPECT_DOUBLE_EQ(p.mean, 50.5);
  EXPECT_EQ(ComputePercentiles({}).n, 0u);
  EXPECT_EQ(ComputePercentiles({7}).p99, 7);
  EXPECT_EQ(ComputePercentiles({NAN, 3}).n, 1u);
}

TEST(Report, ServerPhaseHistogramsOverTheRun) {
  MetricMap before = {{"lfserve_x_ms_bucket{le=\"1\"}", 5}, {"lfserve_x_ms_bucket{le=\"10\"}", 5},
                      {"lfserve_x_ms_bucket{le=\"100\"}", 5}, {"lfserve_x_ms_bucket{le=\"+Inf\"}", 5},
                      {"lfserve_x_ms_sum", 2}, {"lfserve_x_ms_count", 5}};
  MetricMap after = {{"lfserve_x_ms_bucket{le=\"1\"}", 5}, {"lfserve_x_ms_bucket{le=\"10\"}", 55},
                     {"lfserve_x_ms_bucket{le=\"100\"}", 104}, {"lfserve_x_ms_bucket{le=\"+Inf\"}", 105},
                     {"lfserve_x_ms_sum", 2002}, {"lfserve_x_ms_count", 105}};
  HistogramDelta h = DeltaHistogram(before, after, "lfserve_x_ms");
  EXPECT_EQ(h.n, 100u);
  EXPECT_DOUBLE_EQ(h.mean, 20);
  EXPECT_EQ(h.p50_le, 10);   // 50 of 100 at or below 10
  EXPECT_EQ(h.p99_le, 100);  // 99 at or below 100
  EXPECT_EQ(DeltaHistogram(before, after, "lfserve_absent_ms").n, 0u);
  EXPECT_EQ(DeltaHistogram(after, after, "lfserve_x_ms").n, 0u);  // nothing in the run
}

TEST(ModelMix, Parses) {
  auto m = ParseModelMix("a:3,b");
  ASSERT_TRUE(m.ok());
  ASSERT_EQ(m->size(), 2u);
  EXPECT_EQ((*m)[0].name, "a");
  EXPECT_EQ((*m)[0].weight, 3);
  EXPECT_EQ((*m)[1].weight, 1);
  EXPECT_EQ(ParseModelMix("a,,b").status().ToString(), "InvalidArgument: --model: empty model name in 'a,,b'");
  EXPECT_EQ(ParseModelMix("a:0").status().ToString(), "InvalidArgument: --model: weight '0' of 'a' must be a positive number");
  EXPECT_EQ(ParseModelMix("a:nan").status().ToString(),
            "InvalidArgument: --model: weight 'nan' of 'a' must be a positive number");
}

// ---- Against a real lfserve ---------------------------------------------------

// The JSON report of a run that must fail (exit 1) with `errors` streams in
// error.
nlohmann::json FailedRunReport(const lf::testing::RunResult& r, int errors) {
  EXPECT_EQ(r.exit_code, 1) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["errors"], errors) << r.out;
  return j;
}

class LfloadServer : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = lf::testing::TempDir("lfload_test");
    ASSERT_FALSE(dir_.empty());
    ASSERT_EQ(::mkdir((dir_ + "/models").c_str(), 0755), 0);
    chunks_ = lf::testing::WriteSyntheticModel(dir_ + "/models/small.lfm", 3, 4, 3000);
    ASSERT_GT(chunks_, 0);
    ASSERT_TRUE(server_.Start({LFSERVE_BIN, "--listen", "127.0.0.1:0", "--models", dir_ + "/models",
                               "--metrics-listen", "127.0.0.1:0", "--log-level", "warn", "--max-clients", "500",
                               "--max-connections-per-address", "500"},
                              dir_))
        << lf::testing::Slurp(dir_ + "/server.err");
    ASSERT_FALSE(server_.metrics().empty());
  }
  lf::testing::RunResult Load(std::vector<std::string> extra) {
    std::vector<std::string> a = {LFLOAD_BIN, "--connect", server_.address()};
    a.insert(a.end(), extra.begin(), extra.end());
    return lf::testing::RunProgram(a, dir_);
  }
  std::string dir_;
  int chunks_ = 0;
  lf::testing::Server server_;
};

TEST_F(LfloadServer, TwentyClientsCompleteAndAgreeWithTheServer) {
  auto r = Load({"--model", "small", "--clients", "20", "--duration", "30", "--decode", "--view-updates", "50",
                 "--metrics-url", "http://" + server_.metrics() + "/metrics", "--server-pid",
                 std::to_string(server_.pid()), "--sample-ms", "20", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["clients"], 20);
  EXPECT_EQ(j["completed"], 20);
  EXPECT_EQ(j["errors"], 0);
  EXPECT_EQ(j["unfinished"], 0);
  for (const char* k : {"ttfl_ms", "ttc_ms"}) {
    for (const char* p : {"p50", "p95", "p99"}) EXPECT_GT(j[k][p].get<double>(), 0) << k << "." << p;
    EXPECT_LE(j[k]["p50"].get<double>(), j[k]["p99"].get<double>());
  }
  EXPECT_LE(j["ttfl_ms"]["p99"].get<double>(), j["ttc_ms"]["max"].get<double>());
  // The way to level 0, step by step: connect <= Welcome <= StreamStart <= first chunk <= level 0, per stream,
  // so every percentile is ordered too.
  const char* steps[] = {"connect_ms", "welcome_ms", "stream_start_ms", "first_chunk_ms", "ttfl_ms"};
  for (size_t i = 0; i < std::size(steps); ++i) {
    EXPECT_EQ(j[steps[i]]["n"], 20) << steps[i];
    if (i > 0) {
      for (const char* p : {"p50", "p99", "max"}) {
        EXPECT_LE(j[steps[i - 1]][p].get<double>(), j[steps[i]][p].get<double>()) << steps[i] << "." << p;
      }
    }
  }
  EXPECT_GT(j["throughput_mbps"].get<double>(), 0);
  EXPECT_EQ(j["chunks"], 20 * chunks_);
  EXPECT_EQ(j["level_ms"].size(), 3u);
  EXPECT_GT(j["raw_bytes"].get<double>(), 0);  // decoded
  // The server's view of the same run (the preflight ran before the first
  // snapshot, so it is not in the difference).
  const auto& d = j["server"]["metrics_delta"];
  EXPECT_EQ(d["lfserve_sessions_total"].get<double>(), 20);
  EXPECT_EQ(d["lfserve_streams_started_total"].get<double>(), 20);
  EXPECT_EQ(d["lfserve_streams_completed_total"].get<double>(), 20);
  EXPECT_EQ(d["lfserve_chunks_sent_total"].get<double>(), j["chunks"].get<double>());
  EXPECT_EQ(d["lfserve_errors_total(all codes)"].get<double>(), 0);
  // Every byte the server wrote to the 20 load sessions was read by lfload.
  // The server counts a write when it completes, so the preflight's short
  // reply (Welcome + Catalog, under 1 KiB) can land after lfload's first
  // snapshot; the exact equality without a preflight is asserted in
  // MatchesServerBytesExactlyWithoutPreflight.
  const double extra = d["lfserve_bytes_sent_total"].get<double>() - j["bytes_received"].get<double>();
  EXPECT_GE(extra, 0);
  EXPECT_LT(extra, 1024);
  EXPECT_TRUE(j["server"].contains("cpu_seconds"));
  // lfserve's side of the way to level 0: one observation per session.
  for (const char* h : {"accept_queue_ms", "accept_to_hello_ms", "hello_to_welcome_ms", "subscribe_to_level0_ms",
                        "accept_to_level0_ms"}) {
    EXPECT_EQ(j["server"]["phases_ms"][h]["n"], 20) << h;
  }
  EXPECT_LE(j["server"]["phases_ms"]["subscribe_to_level0_ms"]["mean"].get<double>(),
            j["server"]["phases_ms"]["accept_to_level0_ms"]["mean"].get<double>());
  EXPECT_EQ(j["hello_sent_ms"]["n"], 20);
  EXPECT_EQ(j["launch_lag_ms"]["n"], 20);
  EXPECT_GT(j["server"]["rss_bytes_peak"].get<double>(), 0);
  EXPECT_GT(j["view_updates_sent"].get<double>(), -1);
}

TEST_F(LfloadServer, MatchesServerBytesExactlyWithoutPreflight) {
  auto r = Load({"--model", "small", "--clients", "5", "--no-preflight", "--metrics-url",
                 "http://" + server_.metrics() + "/metrics", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  const auto& d = j["server"]["metrics_delta"];
  EXPECT_EQ(d["lfserve_sessions_total"].get<double>(), 5);
  EXPECT_EQ(d["lfserve_bytes_sent_total"].get<double>(), j["bytes_received"].get<double>());
  EXPECT_EQ(d["lfserve_chunks_sent_total"].get<double>(), 5 * chunks_);
}

TEST_F(LfloadServer, HumanTableAndPrefix) {
  auto r = Load({"--model", "small", "--clients", "3", "--max-level", "0"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("3 completed, 0 errors"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("first level"), std::string::npos);
  EXPECT_NE(r.out.find("(12 chunks)"), std::string::npos) << r.out;  // 3 clients x 4 chunks of level 0
}

TEST_F(LfloadServer, UnknownModelIsAClearError) {
  auto r = Load({"--model", "nope", "--clients", "2"});
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("unknown model 'nope'"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("catalog: small"), std::string::npos) << r.err;
  // Without the preflight every stream fails with the server's error.
  auto q = Load({"--model", "nope", "--clients", "2", "--no-preflight", "--json"});
  auto j = FailedRunReport(q, 2);
  EXPECT_EQ(j["completed"], 0);
  EXPECT_NE(q.out.find("ERROR_UNKNOWN_MODEL"), std::string::npos) << q.out;
}

// Protocol 2: a model whose header ends in a codebook streams it in a
// HeaderRest after level 0; protocol 1 (older clients) gets it in StreamStart.
// Both verify byte for byte against the file, with and without reconnects.
TEST_F(LfloadServer, CodebookFollowsLevelZeroInProtocolTwoAndOldClientsGetItFirst) {
  constexpr size_t kCodebook = 20000;
  ASSERT_EQ(::mkdir((dir_ + "/cb").c_str(), 0755), 0);
  ASSERT_GT(lf::testing::WriteSyntheticModel(dir_ + "/cb/cb.lfm", 3, 2, 500, kCodebook), 0);
  lf::testing::Server server;
  ASSERT_TRUE(server.Start({LFSERVE_BIN, "--listen", "127.0.0.1:0", "--models", dir_ + "/cb", "--log-level", "warn"},
                           dir_));
  auto run = [&](const std::string& version, const std::string& max_level) {
    auto r = lf::testing::RunProgram({LFLOAD_BIN, "--connect", server.address(), "--model", "cb", "--clients", "3",
                                      "--verify-dir", dir_ + "/cb", "--protocol-version", version, "--max-level",
                                      max_level, "--json"},
                                     dir_);
    EXPECT_EQ(r.exit_code, 0) << r.err << r.out;
    return nlohmann::json::parse(r.out);
  };
  auto v2 = run("2", "-1"), v1 = run("1", "-1");
  EXPECT_EQ(v2["completed"], 3);
  EXPECT_EQ(v1["completed"], 3);
  EXPECT_EQ(v2["verified_chunks"], 3 * 6);
  EXPECT_EQ(v1["verified_chunks"], 3 * 6);
  // The whole header either way: a HeaderRest frame costs a few bytes more.
  const double extra = v2["bytes_received"].get<double>() - v1["bytes_received"].get<double>();
  EXPECT_GT(extra, 0);
  EXPECT_LT(extra, 3 * 24);
  // Level 0 only: protocol 2 never sends the codebook.
  auto l2 = run("2", "0"), l1 = run("1", "0");
  EXPECT_EQ(l2["completed"], 3);
  EXPECT_EQ(l1["completed"], 3);
  EXPECT_GT(l1["bytes_received"].get<double>() - l2["bytes_received"].get<double>(), 3.0 * kCodebook);
  // Reconnects: every resumed connection gets its own StreamStart, and its
  // HeaderRest before its first chunk above level 0.
  lf::testing::Server dropping;
  ASSERT_TRUE(dropping.Start({LFSERVE_BIN, "--listen", "127.0.0.1:0", "--models", dir_ + "/cb", "--log-level", "warn",
                              "--debug-drop-after-chunks", "2"},
                             dir_));
  auto d = lf::testing::RunProgram({LFLOAD_BIN, "--connect", dropping.address(), "--model", "cb", "--clients", "2",
                                    "--verify-dir", dir_ + "/cb", "--reconnect-backoff-ms", "5", "--json"},
                                   dir_);
  ASSERT_EQ(d.exit_code, 0) << d.err << d.out;
  auto dj = nlohmann::json::parse(d.out);
  EXPECT_EQ(dj["verified_chunks"], 2 * 6);
  EXPECT_GE(dj["reconnects"].get<int>(), 2 * 2);
  // Bad flag.
  auto bad = lf::testing::RunProgram({LFLOAD_BIN, "--connect", server.address(), "--model", "cb",
                                      "--protocol-version", "3"},
                                     dir_);
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("--protocol-version must be 1..2"), std::string::npos) << bad.err;
}

TEST_F(LfloadServer, TimeBoundLeavesHeldSessionsCompleted) {
  auto r = Load({"--model", "small", "--clients", "4", "--hold", "--duration", "0.5", "--json"});
  ASSERT_EQ(r.exit_code, 0) << r.err;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["completed"], 4);
  EXPECT_GE(j["elapsed_s"].get<double>(), 0.5);
}

// Issue 13 (a serving fleet): a dropped connection is opened again and the
// stream resumes with what it holds. The server here drops every connection
// after 3 chunks; lfload used to fail every stream ("server closed the
// connection after 3 of 12 chunks").
TEST_F(LfloadServer, ReconnectsAndResumesWithoutDuplicates) {
  lf::testing::Server dropping;
  ASSERT_TRUE(dropping.Start({LFSERVE_BIN, "--listen", "127.0.0.1:0", "--models", dir_ + "/models", "--log-level",
                              "warn", "--debug-drop-after-chunks", "3"},
                             dir_));
  auto r = lf::testing::RunProgram({LFLOAD_BIN, "--connect", dropping.address(), "--model", "small", "--clients", "5",
                                    "--decode", "--verify-dir", dir_ + "/models", "--reconnect-backoff-ms", "5",
                                    "--json"},
                                   dir_);
  ASSERT_EQ(r.exit_code, 0) << r.err << r.out;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["completed"], 5);
  EXPECT_EQ(j["errors"], 0);
  // 12 chunks, 3 per connection, each connection dropped after its third
  // chunk (before StreamComplete): a fifth connection gets StreamStart with
  // nothing left to send and StreamComplete, so 4 reconnects per stream.
  EXPECT_EQ(j["chunks"], 5 * chunks_);
  EXPECT_EQ(j["verified_chunks"], 5 * chunks_);
  EXPECT_EQ(j["reconnects"], 5 * (chunks_ / 3));
  EXPECT_EQ(j["streams_reconnected"], 5);

  // Without reconnects the first drop is the stream's error.
  auto q = lf::testing::RunProgram({LFLOAD_BIN, "--connect", dropping.address(), "--model", "small", "--clients", "2",
                                    "--reconnect-attempts", "0", "--json"},
                                   dir_);
  EXPECT_EQ(FailedRunReport(q, 2)["reconnects"], 0);
  EXPECT_NE(q.out.find("server closed the connection after 3 of 12 chunks"), std::string::npos) << q.out;
}

// A stream whose server goes away for good gives up after its limit, naming
// the cause.
TEST_F(LfloadServer, GivesUpAfterReconnectAttempts) {
  auto* server = new lf::testing::Server;
  ASSERT_TRUE(server->Start({LFSERVE_BIN, "--listen", "127.0.0.1:0", "--models", dir_ + "/models", "--log-level",
                             "warn", "--debug-drop-after-chunks", "1"},
                            dir_));
  std::string address = server->address();
  // Each connection brings one chunk, so failures never add up while the
  // server runs; once it is gone every connect is refused.
  std::thread killer([server] {
    std::this_thread::sleep_for(std::chrono::milliseconds(150));
    delete server;
  });
  auto r = lf::testing::RunProgram({LFLOAD_BIN, "--connect", address, "--model", "small", "--clients", "1",
                                    "--no-preflight", "--reconnect-attempts", "3", "--reconnect-backoff-ms", "100",
                                    "--json"},
                                   dir_);
  killer.join();
  EXPECT_EQ(r.exit_code, 1) << r.out;
  auto j = nlohmann::json::parse(r.out);
  EXPECT_EQ(j["errors"], 1);
  EXPECT_NE(r.out.find("gave up after 4 failed connections to " + address + " (--reconnect-attempts 3)"),
            std::string::npos)
      << r.out;
  EXPECT_NE(r.out.find("Connection refused"), std::string::npos) << r.out;
}

TEST(LfloadBadInput, UnreachableServer) {
  std::string dir = lf::testing::TempDir("lfload_bad");
  // Port 1 on loopback: nothing listens there in a test environment.
  auto r = lf::testing::RunProgram({LFLOAD_BIN, "--connect", "127.0.0.1:1", "--model", "m"}, dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot connect to 127.0.0.1:1"), std::string::npos) << r.err;
  auto q = lf::testing::RunProgram({LFLOAD_BIN, "--connect", "127.0.0.1:1", "--model", "m", "--no-preflight",
                                    "--clients", "3", "--json"},
                                   dir);
  FailedRunReport(q, 3);
  EXPECT_NE(q.err.find("3 of 3 streams did not complete"), std::string::npos) << q.err;
}

// A listener on 127.0.0.1 that accepts and, per connection, sends `reply`
// (maybe nothing) and then stays silent until the test ends.
class SilentServer {
 public:
  explicit SilentServer(std::string reply) : reply_(std::move(reply)) {
    fd_ = lf::testing::ListenOnLoopback(16, &port_);
    thread_ = std::thread([this] {
      for (;;) {
        int c = ::accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
        if (c < 0) return;
        if (!reply_.empty()) (void)!::send(c, reply_.data(), reply_.size(), MSG_NOSIGNAL);
        held_.push_back(c);
      }
    });
  }
  ~SilentServer() {
    ::shutdown(fd_, SHUT_RDWR);
    thread_.join();
    for (int c : held_) ::close(c);
    ::close(fd_);
  }
  std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

 private:
  std::string reply_;
  int fd_ = -1;
  uint16_t port_ = 0;
  std::vector<int> held_;
  std::thread thread_;
};

// Issue 14, finding 2: lfload used to wait forever for a catalog from a server
// that accepts and says nothing, or stalls after Welcome (with or without the
// preflight, whatever --duration said). `timeout 30` turns a hang into 124.
TEST(LfloadBadInput, SilentOrStalledServerTimesOut) {
  std::string dir = lf::testing::TempDir("lfload_silent");
  proto::ServerMessage w;
  w.mutable_welcome()->set_protocol_version(proto::kProtocolVersion);
  w.mutable_welcome()->set_max_server_frame_bytes(1 << 20);
  std::string welcome;
  ASSERT_TRUE(proto::AppendFrame(w, 1 << 20, &welcome).ok());
  struct Case {
    std::string reply, message;
  } cases[] = {{"", "the server accepted and sent nothing"},
               {welcome, "the server sent Welcome, then nothing more"},
               {welcome.substr(0, 2), "the server sent 2 bytes but no complete Welcome"}};
  for (const Case& c : cases) {
    SilentServer server(c.reply);
    auto t0 = std::chrono::steady_clock::now();
    auto r = lf::testing::RunProgram({"/usr/bin/timeout", "30", LFLOAD_BIN, "--connect", server.address(), "--model", "m",
                                      "--duration", "1"},
                                     dir);
    double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_EQ(r.exit_code, 1) << c.message << ": " << r.err;
    EXPECT_NE(r.err.find("no catalog within 1000 ms (" + c.message + ")"), std::string::npos) << r.err;
    EXPECT_LT(took, 10.0);
    // Without the preflight the run's time bound ends the streams: unfinished, exit 1.
    auto q = lf::testing::RunProgram({"/usr/bin/timeout", "30", LFLOAD_BIN, "--connect", server.address(), "--model", "m",
                                      "--duration", "1", "--no-preflight", "--clients", "2"},
                                     dir);
    EXPECT_EQ(q.exit_code, 1) << q.err;
    EXPECT_NE(q.err.find("2 of 2 streams did not complete"), std::string::npos) << q.err;
  }
}

TEST(LfloadBadInput, BadFlags) {
  std::string dir = lf::testing::TempDir("lfload_flags");
  struct Case {
    std::vector<std::string> args;
    std::string message;
  } cases[] = {
      {{"--model", "m", "--clients", "0"}, "--clients must be in 1..1000000"},
      {{"--model", "m", "--connect", "localhost"}, "--connect must be HOST:PORT"},
      {{"--model", "m", "--connect", "127.0.0.1:99999"}, "--connect must be HOST:PORT"},
      {{"--model", "m", "--duration", "0"}, "--duration must be > 0"},
      {{"--model", "m", "--view-updates", "-1"}, "--view-updates must be in 0..1000"},
      {{"--model", "a:x"}, "weight 'x' of 'a'"},
      {{"--clients", "3"}, "--model"},
      {{"--model", "m", "--bogus"}, "--bogus"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> a = {LFLOAD_BIN};
    a.insert(a.end(), c.args.begin(), c.args.end());
    auto r = lf::testing::RunProgram(a, dir);
    EXPECT_EQ(r.exit_code, 2) << c.message << ": " << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << r.err;
  }
  // Not loopback: refused unless --allow-remote (nothing is contacted).
  auto r = lf::testing::RunProgram({LFLOAD_BIN, "--model", "m", "--connect", "192.0.2.1:7878"}, dir);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("not a loopback address"), std::string::npos) << r.err;
  auto m = lf::testing::RunProgram({LFLOAD_BIN, "--model", "m", "--metrics-url", "http://192.0.2.1:9464/metrics"}, dir);
  EXPECT_EQ(m.exit_code, 1);
  EXPECT_NE(m.err.find("--metrics-url host '192.0.2.1' is not a loopback address"), std::string::npos) << m.err;
  auto h = lf::testing::RunProgram({LFLOAD_BIN, "--model", "m", "--metrics-url", "https://127.0.0.1:1/metrics"}, dir);
  EXPECT_EQ(h.exit_code, 2);
  EXPECT_NE(h.err.find("must start with http://"), std::string::npos) << h.err;
}

TEST(Loopback, Hosts) {
  EXPECT_TRUE(IsLoopbackHost("127.0.0.1"));
  EXPECT_TRUE(IsLoopbackHost("127.3.4.5"));
  EXPECT_TRUE(IsLoopbackHost("::1"));
  EXPECT_FALSE(IsLoopbackHost("192.0.2.1"));
  EXPECT_FALSE(IsLoopbackHost("10.0.0.1"));
}

}  // namespace
}  // namespace lf::load
