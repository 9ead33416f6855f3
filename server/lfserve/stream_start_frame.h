// The StreamStart frame without copying the model header: the frame is
// head + header (the model file's bytes, straight from its memory map) + tail,
// byte for byte what Protobuf would produce for the whole message (fields in
// number order: 1-4 in head, 5 = header, 6-9 in tail). Saves two copies and
// two allocations of the header (50 KB for a 2SP codebook) per Subscribe.
#pragma once

#include <cstdint>
#include <span>
#include <string>

#include "protocol/lfproto.pb.h"

namespace lf::serve {

// `start` must not have its header set. Appends to *head and *tail.
void AppendStreamStartFrame(const proto::StreamStart& start, std::span<const uint8_t> header, std::string* head,
                            std::string* tail);

}  // namespace lf::serve
