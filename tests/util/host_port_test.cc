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

// `address` splits into `host` and `port`.
void ExpectSplit(const std::string& address, const std::string& host, uint16_t port) {
  Split s = SplitOf(address);
  ASSERT_TRUE(s.status.ok()) << address << ": " << s.status.ToString();
  EXPECT_EQ(s.host, host) << address;
  EXPECT_EQ(s.port, port) << address;
}

TEST(SplitHostPort, NamesAndIpv4) {
  ExpectSplit("127.0.0.1:7878", "127.0.0.1", 7878);
  ExpectSplit("lf.example.org:65535", "lf.example.org", 65535);
  ExpectSplit("localhost:0", "localhost", 0);  // a listener's "any free port"
}

TEST(SplitHostPort, Ipv6) {
  ExpectSplit("[::1]:7878", "::1", 7878);
  ExpectSplit("[fe80::1%eth0]:1", "fe80::1%eth0", 1);
  // Without brackets the last colon separates the port.
  ExpectSplit("::1:7878", "::1", 7878);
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
