#include "protocol/validate.h"

#include <cmath>
#include <limits>

#include <gtest/gtest.h>

namespace lf::proto {
namespace {

// The error of a field of `bytes` bytes over a limit of `limit`.
std::string TooLong(const std::string& field, size_t bytes, size_t limit) {
  return "InvalidArgument: " + field + " is " + std::to_string(bytes) + " bytes, over the limit of " +
         std::to_string(limit);
}

std::string Serialize(const google::protobuf::MessageLite& m) { return m.SerializeAsString(); }
std::span<const uint8_t> Span(const std::string& s) { return {reinterpret_cast<const uint8_t*>(s.data()), s.size()}; }

ClientMessage GoodView() {
  ClientMessage m;
  View* v = m.mutable_view_update()->mutable_view();
  v->mutable_eye()->set_z(3);
  v->mutable_direction()->set_z(-1);
  v->set_fov_y_deg(40);
  return m;
}

TEST(ParseClientMessage, CorruptedBytes) {
  const std::string junk = "\xff\xff\xff\xff";
  EXPECT_EQ(ParseClientMessage(Span(junk), {}).status().ToString(),
            "Corruption: frame of 4 bytes is not a ClientMessage");
  // A valid Hello with its last byte cut off.
  ClientMessage m;
  m.mutable_hello()->set_client_name("abcdef");
  std::string s = Serialize(m);
  s.pop_back();
  EXPECT_EQ(ParseClientMessage(Span(s), {}).status().ToString(), "Corruption: frame of " +
                                                                      std::to_string(s.size()) +
                                                                      " bytes is not a ClientMessage");
}

TEST(ParseClientMessage, EmptyEnvelope) {
  EXPECT_EQ(ParseClientMessage({}, {}).status().ToString(), "InvalidArgument: empty or unknown message");
  // A field number this version does not know is skipped: still "unknown".
  const std::string future("\xfa\x06\x00", 3);  // field 111, length 0
  EXPECT_EQ(ParseClientMessage(Span(future), {}).status().ToString(), "InvalidArgument: empty or unknown message");
}

TEST(ValidateClientMessage, Limits) {
  ClientLimits lim;
  lim.max_name_bytes = 4;
  lim.max_token_bytes = 3;
  lim.max_held_bitmap_bytes = 2;
  ClientMessage m;
  m.mutable_subscribe()->set_model("");
  EXPECT_EQ(ValidateClientMessage(m, lim).ToString(), "InvalidArgument: subscribe.model is empty");
  // Each field over its limit is refused, named with its size and the limit;
  // within the limit, the next field of the same message is tried.
  const struct {
    const char* name;
    std::string* (*field)(ClientMessage&);
    std::string over, within;
    size_t limit;
  } fields[] = {
      {"hello.client_name", [](ClientMessage& c) { return c.mutable_hello()->mutable_client_name(); }, "12345", "1234",
       4},
      {"hello.access_token", [](ClientMessage& c) { return c.mutable_hello()->mutable_access_token(); }, "abcd", "abc",
       3},
      {"subscribe.model", [](ClientMessage& c) { return c.mutable_subscribe()->mutable_model(); }, "abcde", "ab", 4},
      {"subscribe.held_chunks", [](ClientMessage& c) { return c.mutable_subscribe()->mutable_held_chunks(); }, "xyz",
       "xy", 2},
  };
  for (const auto& f : fields) {
    *f.field(m) = f.over;
    EXPECT_EQ(ValidateClientMessage(m, lim).ToString(), TooLong(f.name, f.over.size(), f.limit));
    *f.field(m) = f.within;
  }
  EXPECT_TRUE(ValidateClientMessage(m, lim).ok());
}

TEST(ValidateView, Extremes) {
  ClientLimits lim;
  ClientMessage m = GoodView();
  EXPECT_TRUE(ValidateClientMessage(m, lim).ok());
  View* v = m.mutable_view_update()->mutable_view();
  const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
  v->mutable_eye()->set_x(nan);
  EXPECT_EQ(ValidateClientMessage(m, lim).ToString(), "InvalidArgument: view_update: view has a NaN or infinite value");
  v->mutable_eye()->set_x(inf);
  EXPECT_EQ(ValidateClientMessage(m, lim).ToString(), "InvalidArgument: view_update: view has a NaN or infinite value");
  v->mutable_eye()->set_x(0);
  v->mutable_up()->set_y(nan);  // the optional up is checked too; zero is allowed (means the default)
  EXPECT_EQ(ValidateClientMessage(m, lim).ToString(), "InvalidArgument: view_update: view has a NaN or infinite value");
  v->mutable_up()->set_y(0);
  EXPECT_TRUE(ValidateClientMessage(m, lim).ok());
  v->mutable_eye()->set_x(2e6);
  EXPECT_EQ(ValidateClientMessage(m, lim).ToString(),
            "InvalidArgument: view_update: view eye is farther than 1000000.000000 from the centre");
  v->mutable_eye()->set_x(0);
  v->mutable_direction()->set_z(0);
  EXPECT_EQ(ValidateClientMessage(m, lim).ToString(), "InvalidArgument: view_update: view direction is zero");
  v->mutable_direction()->set_z(-1e-300);
  EXPECT_TRUE(ValidateClientMessage(m, lim).ok());
  for (double fov : {0.0, -1.0, 180.0, 1000.0}) {
    v->set_fov_y_deg(fov);
    EXPECT_EQ(ValidateClientMessage(m, lim).ToString(), "InvalidArgument: view_update: view fov_y_deg must be in (0, 180)");
  }
  v->set_fov_y_deg(1e-9);
  EXPECT_TRUE(ValidateClientMessage(m, lim).ok());
  v->set_aspect(-1);
  EXPECT_EQ(ValidateClientMessage(m, lim).ToString(), "InvalidArgument: view_update: view aspect must be in [0, 100]");
  ClientMessage none;
  none.mutable_view_update();
  EXPECT_EQ(ValidateClientMessage(none, lim).ToString(), "InvalidArgument: view_update has no view");
}

// Protocol 2: StreamStart.header_rest_bytes and HeaderRest, against the header
// limit (the sum for StreamStart; a HeaderRest alone). Truncated and corrupted
// HeaderRest frames do not parse.
TEST(ValidateServerMessage, HeaderRest) {
  ServerLimits lim;
  lim.max_header_bytes = 100;
  ServerMessage m;
  StreamStart* s = m.mutable_stream_start();
  s->add_chunks_per_level(1);
  s->set_chunk_count(1);
  s->set_header(std::string(60, 'h'));
  s->set_header_rest_bytes(40);
  EXPECT_TRUE(ValidateServerMessage(m, lim).ok());
  s->set_header_rest_bytes(41);
  EXPECT_EQ(ValidateServerMessage(m, lim).ToString(),
            "InvalidArgument: stream_start.header_rest_bytes 41 makes the header longer than the limit of 100 bytes");
  s->set_header_rest_bytes(UINT32_MAX);
  EXPECT_FALSE(ValidateServerMessage(m, lim).ok());
  ServerMessage r;
  r.mutable_header_rest()->set_stream_id(1);
  r.mutable_header_rest()->set_data(std::string(100, 'c'));
  EXPECT_TRUE(ValidateServerMessage(r, lim).ok());
  EXPECT_EQ(MessageName(r), std::string("header_rest"));
  r.mutable_header_rest()->set_data(std::string(101, 'c'));
  EXPECT_EQ(ValidateServerMessage(r, lim).ToString(), TooLong("header_rest.data", 101, 100));
  // The wire form, truncated at every byte and with a length beyond its end.
  r.mutable_header_rest()->set_data(std::string(50, 'c'));
  std::string wire = r.SerializeAsString();
  for (size_t n = 1; n < wire.size(); ++n) {
    auto p = ParseServerMessage({reinterpret_cast<const uint8_t*>(wire.data()), n}, lim);
    EXPECT_FALSE(p.ok()) << n;
  }
  std::string bad = wire;
  bad[bad.size() - 51] = static_cast<char>(90);  // data's length says 90, 50 bytes follow
  EXPECT_FALSE(ParseServerMessage({reinterpret_cast<const uint8_t*>(bad.data()), bad.size()}, lim).ok());
  auto ok = ParseServerMessage({reinterpret_cast<const uint8_t*>(wire.data()), wire.size()}, lim);
  ASSERT_TRUE(ok.ok());
  EXPECT_EQ(ok->header_rest().data().size(), 50u);
}

TEST(ValidateServerMessage, StreamStartAndChunk) {
  ServerLimits lim;
  lim.max_chunk_bytes = 10;
  lim.max_levels = 3;
  ServerMessage m;
  StreamStart* s = m.mutable_stream_start();
  EXPECT_EQ(ValidateServerMessage(m, lim).ToString(),
            "InvalidArgument: stream_start.chunks_per_level has 0 levels, expected 1 to 3");
  s->add_chunks_per_level(2);
  s->add_chunks_per_level(3);
  s->set_chunk_count(4);
  EXPECT_EQ(ValidateServerMessage(m, lim).ToString(),
            "InvalidArgument: stream_start.chunks_per_level sums to 5, not chunk_count 4");
  s->set_chunk_count(5);
  s->set_max_level(2);
  EXPECT_EQ(ValidateServerMessage(m, lim).ToString(),
            "InvalidArgument: stream_start.max_level 2 is beyond the model's levels");
  s->set_max_level(1);
  EXPECT_TRUE(ValidateServerMessage(m, lim).ok());
  Chunk* c = m.mutable_chunk();
  c->set_data(std::string(11, 'x'));
  EXPECT_EQ(ValidateServerMessage(m, lim).ToString(), TooLong("chunk.data", 11, 10));
  c->set_data("x");
  c->set_raw_size(11);
  EXPECT_EQ(ValidateServerMessage(m, lim).ToString(), "InvalidArgument: chunk.raw_size 11 is over the limit of 10");
  c->set_raw_size(1);
  c->set_compression(7);
  EXPECT_EQ(ValidateServerMessage(m, lim).ToString(), "InvalidArgument: chunk.compression 7 is unknown");
}


TEST(MakeError, FieldsAndValidity) {
  ServerLimits lim;
  ServerMessage m = MakeError(ERROR_LIMIT, "ResourceExhausted: too many sessions", /*fatal=*/true);
  ASSERT_TRUE(m.has_error());
  EXPECT_EQ(m.error().code(), ERROR_LIMIT);
  EXPECT_EQ(m.error().message(), "ResourceExhausted: too many sessions");
  EXPECT_TRUE(m.error().fatal());
  EXPECT_EQ(m.error().stream_id(), 0u);
  EXPECT_TRUE(ValidateServerMessage(m, lim).ok());
  ServerMessage s = MakeError(ERROR_UNKNOWN_MODEL, "unknown model x", /*fatal=*/false, 7);
  EXPECT_FALSE(s.error().fatal());
  EXPECT_EQ(s.error().stream_id(), 7u);
  EXPECT_STREQ(MessageName(s), "error");
}

}  // namespace
}  // namespace lf::proto
