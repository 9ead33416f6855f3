#include <gtest/gtest.h>

#include <string>

#include "common/util/host_port.h"

namespace lf {
namespace {

struct Split {
  Status status;
  std::string host;
  uint16_t port = 0;
};

Split SplitOf(const std::string& address) {
  Split s;
  s.status = SplitHostPort(address, &s.host, &s.port);
  return s;
}

TEST(SplitHostPort, NamesAndIpv4) {
  Split s = SplitOf("127.0.0.1:7878");
  ASSERT_TRUE(s.status.ok()) << s.status.ToString();
  EXPECT_EQ(s.host, "127.0.0.1");
  EXPECT_EQ(s.port, 7878);
  s = SplitOf("lf.example.org:65535");
  ASSERT_TRUE(s.status.ok()) << s.status.ToString();
  EXPECT_EQ(s.host, "lf.example.org");
  EXPECT_EQ(s.port, 65535);
  s = SplitOf("localhost:0");  // a listener's "any free port"
  ASSERT_TRUE(s.status.ok()) << s.status.ToString();
  EXPECT_EQ(s.port, 0);
}

TEST(SplitHostPort, Ipv6) {
  Split s = SplitOf("[::1]:7878");
  ASSERT_TRUE(s.status.ok()) << s.status.ToString();
  EXPECT_EQ(s.host, "::1");
  EXPECT_EQ(s.port, 7878);
  s = SplitOf("[fe80::1%eth0]:1");
  ASSERT_TRUE(s.status.ok()) << s.status.ToString();
  EXPECT_EQ(s.host, "fe80::1%eth0");
  EXPECT_EQ(s.port, 1);
  // Without brackets the last colon separates the port.
  s = SplitOf("::1:7878");
  ASSERT_TRUE(s.status.ok()) << s.status.ToString();
  EXPECT_EQ(s.host, "::1");
  EXPECT_EQ(s.port, 7878);
}

TEST(SplitHostPort, ErrorsQuoteTheAddress) {
  const std::pair<const char*, const char*> bad[] = {
      {"", "InvalidArgument: address '' is not host:port"},
      {"nowhere", "InvalidArgument: address 'nowhere' is not host:port"},
      {":7878", "InvalidArgument: address ':7878' is not host:port"},
      {"[::1]7878", "InvalidArgument: address '[::1]7878' is not [host]:port"},
      {"[::1]", "InvalidArgument: address '[::1]' is not [host]:port"},
      {"[::1:7878", "InvalidArgument: address '[::1:7878' is not [host]:port"},
      {"[]:7878", "InvalidArgument: address '[]:7878' is not [host]:port"},
      {"host:", "InvalidArgument: address 'host:' has no valid port (0-65535)"},
      {"[::1]:", "InvalidArgument: address '[::1]:' has no valid port (0-65535)"},
      {"host:65536", "InvalidArgument: address 'host:65536' has no valid port (0-65535)"},
      {"host:-1", "InvalidArgument: address 'host:-1' has no valid port (0-65535)"},
      {"host:80x", "InvalidArgument: address 'host:80x' has no valid port (0-65535)"},
      {"host:99999999999999999999", "InvalidArgument: address 'host:99999999999999999999' has no valid port (0-65535)"},
  };
  for (const auto& [address, message] : bad) EXPECT_EQ(SplitOf(address).status.ToString(), message) << address;
}

}  // namespace
}  // namespace lf
