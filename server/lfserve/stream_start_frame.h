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

// Protocol 2's HeaderRest frame without copying the rest of the header: *head
// gets everything up to the data (the `rest_size` bytes that follow it), byte
// for byte what Protobuf would produce for the whole message.
void AppendHeaderRestFrame(uint32_t stream_id, size_t rest_size, std::string* head);

// Where a model header may be cut for protocol 2: the offset of its codebooks
// (ModelHeader field 10) when they are the header's last fields and the model
// is 2SP (whose level 0 uses no codebook); header.size() (nothing deferred)
// otherwise: another kind, no codebooks, other fields after them, or bytes that
// are not a well-formed message.
size_t DeferredHeaderOffset(uint32_t kind, std::span<const uint8_t> header);

}  // namespace lf::serve
