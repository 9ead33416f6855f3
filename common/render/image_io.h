// Image files: PNG (8-bit sRGB) and OpenEXR (half-float linear RGB).
//
// Every write is atomic: the file either keeps its old content or holds the
// whole new image (temporary file + rename). Every read error names the file.
#pragma once

#include <string>

#include "common/render/image.h"
#include "common/util/status.h"

namespace lf {

// 8-bit RGB PNG, linear values clamped to [0, 1] and sRGB-encoded.
Status WritePng(const std::string& path, const Image& img);
// 8-bit RGB PNG written verbatim (index / colour maps).
Status WritePng8(const std::string& path, const Image8& img);
// OpenEXR 3 scanline file, RGB half-float channels, linear, ZIP compression.
Status WriteExr(const std::string& path, const Image& img);
// By extension (case-insensitive): ".png" or ".exr"; anything else is
// InvalidArgument naming the path.
Status WriteImage(const std::string& path, const Image& img);

// Reads PNG (any bit depth / colour type; converted to linear RGB, alpha dropped)
// or EXR (R, G, B channels; a missing channel reads as 0; Y-only as grey). The
// format is chosen by the file's magic bytes, not its name. Errors: NotFound /
// IOError for missing or unreadable files, Corruption for truncated or damaged
// content, InvalidArgument for an unknown format; the message names the path.
StatusOr<Image> ReadImage(const std::string& path);

// Upper limit on width * height accepted by the readers (guards allocation
// against oversized headers).
inline constexpr long long kMaxImagePixels = 1LL << 26;  // 8192 x 8192

}  // namespace lf
