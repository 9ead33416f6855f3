// Seed inputs shared by several fuzz targets, made by the real encoders:
// small 2SP and SPP model files, their chunks, and the server frames that
// stream them. Built once per process (each costs a few milliseconds).
#pragma once

#include <string>
#include <vector>

#include "common/codec/model_file.h"
#include "common/model/spp_model.h"
#include "common/model/two_sphere.h"
#include "protocol/lfproto.pb.h"
#include "tests/fuzz/fuzz_util.h"

namespace lf::fuzz {

// A complete 2SP model of levels 0..2 (a few refined pairs), synthetic colours.
const model::TwoSphereModel& TinyTwoSphereModel();
// Its model file; codebook 0: every group explicit, else VQ with that many
// entries; chunk coding 1 (plain bytes, files before coding 2), 2 (rANS
// streams) or 3 (streams, context-coded where smaller).
const Bytes& TwoSphereFile(uint32_t codebook, uint32_t coding = model::kTwoSphereFormatVersion);
// TwoSphereFile(16, 3) with every non-empty stream of levels >= 1 context-coded
// (method 3), which the tiny model's short streams would not choose.
const Bytes& TwoSphereContextFile();

// SPP model files of a root pencil and its three corner children, 8x8 texels:
// variant 0 lossless with depth and warp residuals (codings 0, 1), 1 lossy
// WebP (2), 2 near-lossless with warp (3, 4), 3 rate target (5, 6 and others),
// 4 centre plane, two layers, no depth, 5 bounded-error depth (depth coding
// 1, 2 texels) with lossless colour and warp, 6 rate target with the depth
// bound chosen per image.
inline constexpr int kSppVariants = 7;
const Bytes& SppFile(int variant);

// The model header message of a model file above (the bytes StreamStart carries).
Bytes HeaderOf(const Bytes& file);

// Every model file above.
std::vector<const Bytes*> AllModelFiles();

// The server's frames payloads (not length-prefixed) streaming `file`:
// StreamStart, then one Chunk message per chunk, LevelComplete, StreamComplete.
std::vector<proto::ServerMessage> StreamMessages(const Bytes& file);
// Protocol 2's form of the same stream: the header without its codebooks in
// StreamStart (header_rest_bytes), a HeaderRest before the first chunk above level 0.
std::vector<proto::ServerMessage> StreamMessagesV2(const Bytes& file);
// One ClientMessage of each kind.
std::vector<proto::ClientMessage> SampleClientMessages();

}  // namespace lf::fuzz
