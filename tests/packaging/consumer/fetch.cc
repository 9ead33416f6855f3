// lf_fetch HOST PORT MODEL: streams MODEL from lfserve with the installed
// client library and prints what arrived as one JSON line.
#include <cstdio>
#include <cstdlib>
#include <string>

#include "client/lib/stream_client.h"

int main(int argc, char** argv) {
  if (argc != 4) {
    std::fprintf(stderr, "usage: lf_fetch HOST PORT MODEL\n");
    return 2;
  }
  lf::client::StreamOptions o;
  o.connect.host = argv[1];
  o.connect.port = static_cast<uint16_t>(std::atoi(argv[2]));
  o.model = argv[3];
  o.client_name = "lf_fetch";
  lf::client::StreamClient c(o);
  lf::Status s = c.Start();
  if (s.ok()) s = c.Wait(60000);
  if (!s.ok()) {
    std::fprintf(stderr, "lf_fetch: %s\n", s.ToString().c_str());
    return 1;
  }
  auto m = c.model();
  std::printf("{\"chunks\": %u, \"held\": %u, \"levels_complete\": %u, \"bytes\": %llu}\n", m->chunk_count(),
              m->held_chunks(), m->complete_levels(), static_cast<unsigned long long>(c.stats().bytes_received));
  return m->held_chunks() == m->chunk_count() ? 0 : 1;
}
