#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "common/render/image.h"
#include "common/render/image_io.h"
#include "common/util/file.h"
#include "tests/util/temp_dir_test.h"

namespace lf {
namespace {

namespace fs = std::filesystem;

using ImageIoTest = testing::TempDirTest;

Image Gradient(int w, int h) {
  Image img(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      img.set(x, y, (x + 0.5f) / w, (y + 0.5f) / h, 0.25f + 0.5f * ((x + y) % 2));
  return img;
}

// Plain write (no fsync): the damaged copies are many and short-lived.
void WriteBytes(const std::string& path, const std::vector<uint8_t>& b) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
  ASSERT_TRUE(out.good()) << path;
}

TEST(Srgb, RoundTripsAndExtremes) {
  for (int i = 0; i < 256; ++i) {
    float lin = SrgbToLinear(i / 255.0f);
    EXPECT_EQ(LinearToSrgb8(lin), i) << i;
  }
  EXPECT_EQ(LinearToSrgb(std::numeric_limits<float>::quiet_NaN()), 0.0f);
  EXPECT_EQ(LinearToSrgb(-1.0f), 0.0f);
  EXPECT_EQ(LinearToSrgb(std::numeric_limits<float>::infinity()), 1.0f);
  EXPECT_EQ(LinearToSrgb8(2.0f), 255);
  EXPECT_EQ(SrgbToLinear(1.0f), 1.0f);
}

TEST_F(ImageIoTest, PngRoundTripWithinQuantisation) {
  Image img = Gradient(37, 23);
  ASSERT_TRUE(WriteImage(Path("a.png"), img).ok());
  auto back = ReadImage(Path("a.png"));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->width, 37);
  ASSERT_EQ(back->height, 23);
  for (size_t i = 0; i < img.rgb.size(); ++i) {
    // Half an 8-bit sRGB step, in encoded units.
    EXPECT_NEAR(LinearToSrgb(back->rgb[i]), LinearToSrgb(img.rgb[i]), 0.5 / 255 + 1e-6) << i;
  }
  // Reading what was read and writing again is exact.
  ASSERT_TRUE(WritePng(Path("b.png"), *back).ok());
  auto again = ReadImage(Path("b.png"));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(again->rgb, back->rgb);
}

TEST_F(ImageIoTest, ExrRoundTripWithinHalfPrecision) {
  Image img = Gradient(19, 31);
  img.set(0, 0, 4.5f, 0.0f, 1e-3f);  // HDR and small values survive
  ASSERT_TRUE(WriteImage(Path("a.EXR"), img).ok());
  auto back = ReadImage(Path("a.EXR"));
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->width, 19);
  ASSERT_EQ(back->height, 31);
  for (size_t i = 0; i < img.rgb.size(); ++i)
    EXPECT_NEAR(back->rgb[i], img.rgb[i], std::abs(img.rgb[i]) * (1.0 / 1024) + 1e-7) << i;
  EXPECT_NEAR(back->at(0, 0)[0], 4.5f, 1e-3);
}

TEST_F(ImageIoTest, Png8IsVerbatim) {
  Image8 m(5, 4);
  for (size_t i = 0; i < m.rgb.size(); ++i) m.rgb[i] = static_cast<uint8_t>(i * 7);
  ASSERT_TRUE(WritePng8(Path("m.png"), m).ok());
  auto bytes = ReadFileBytes(Path("m.png"));
  ASSERT_TRUE(bytes.ok());
  auto back = ReadImage(Path("m.png"));
  ASSERT_TRUE(back.ok());
  for (size_t i = 0; i < m.rgb.size(); ++i) EXPECT_EQ(LinearToSrgb8(back->rgb[i]), m.rgb[i]);
}

TEST_F(ImageIoTest, WriteErrors) {
  Image empty;
  Status s = WritePng(Path("e.png"), empty);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("e.png"), std::string::npos);
  s = WriteImage(Path("x.jpg"), Gradient(2, 2));
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("x.jpg"), std::string::npos);
  EXPECT_FALSE(fs::exists(Path("x.jpg")));
  Image bad(3, 3);
  bad.rgb.pop_back();
  EXPECT_EQ(WriteExr(Path("bad.exr"), bad).code(), Status::Code::kInvalidArgument);
  // Unwritable directory: error, nothing left behind.
  s = WritePng(Path("no/such/dir/a.png"), Gradient(2, 2));
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("no/such/dir/a.png"), std::string::npos) << s.message();
  EXPECT_FALSE(WriteExr(Path("no/such/dir/a.exr"), Gradient(2, 2)).ok());
}

TEST_F(ImageIoTest, FailedWriteKeepsOldFile) {
  ASSERT_TRUE(WritePng(Path("keep.png"), Gradient(4, 4)).ok());
  Image bad(3, 3);
  bad.rgb.resize(2);
  EXPECT_FALSE(WritePng(Path("keep.png"), bad).ok());
  auto back = ReadImage(Path("keep.png"));
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->width, 4);
  size_t entries = 0;
  for (auto& e : fs::directory_iterator(dir_)) { (void)e; ++entries; }
  EXPECT_EQ(entries, 1u);  // no temporary files left
}

TEST_F(ImageIoTest, ReadMissingAndUnknown) {
  auto r = ReadImage(Path("missing.png"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("missing.png"), std::string::npos);
  WriteBytes(Path("text.png"), {'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd'});
  r = ReadImage(Path("text.png"));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Status::Code::kInvalidArgument);
  EXPECT_NE(r.status().message().find("text.png: not a PNG or OpenEXR file"), std::string::npos);
  WriteBytes(Path("empty.exr"), {});
  r = ReadImage(Path("empty.exr"));
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Status::Code::kCorruption);
  EXPECT_NE(r.status().message().find("empty.exr: empty file"), std::string::npos);
}

// An EXR whose data window is far larger than its bytes could hold is refused
// from the header, before OpenEXR opens it (OpenEXR sizes its line buffers from
// the window: a 468-byte file declaring a 16,777,233-pixel line took 237 MB).
TEST_F(ImageIoTest, HugeExrDataWindowIsRefusedBeforeOpening) {
  std::string p = Path("w.exr");
  ASSERT_TRUE(WriteImage(p, Gradient(16, 12)).ok());
  auto bytes = ReadFileBytes(p);
  ASSERT_TRUE(bytes.ok());
  const std::string key("dataWindow\0box2i\0", 17);
  auto it = std::search(bytes->begin(), bytes->end(), key.begin(), key.end());
  ASSERT_NE(it, bytes->end());
  size_t v = static_cast<size_t>(it - bytes->begin()) + key.size() + 4;  // past the int32 size
  const int32_t box[4] = {0, 0, 16777232, 0};                           // 16,777,233 x 1
  for (int k = 0; k < 4; ++k)
    for (int b = 0; b < 4; ++b) (*bytes)[v + 4 * k + b] = static_cast<uint8_t>(static_cast<uint32_t>(box[k]) >> (8 * b));
  std::string bad = Path("wide.exr");
  WriteBytes(bad, *bytes);
  auto r = ReadImage(bad);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Status::Code::kCorruption);
  EXPECT_NE(r.status().message().find("wide.exr: damaged EXR header: data window 16777233x1 is out of range"),
            std::string::npos)
      << r.status().ToString();
}

// Every truncation of a PNG and an EXR is refused with Corruption naming the file.
TEST_F(ImageIoTest, TruncatedFilesAreRefused) {
  for (const char* name : {"t.png", "t.exr"}) {
    std::string p = Path(name);
    ASSERT_TRUE(WriteImage(p, Gradient(16, 12)).ok());
    auto full = ReadFileBytes(p);
    ASSERT_TRUE(full.ok());
    std::string cut = Path(std::string("cut_") + name);
    int checked = 0;
    for (size_t len = 8; len < full->size(); len += std::max<size_t>(1, full->size() / 60)) {
      std::vector<uint8_t> b(full->begin(), full->begin() + len);
      WriteBytes(cut, b);
      auto r = ReadImage(cut);
      ASSERT_FALSE(r.ok()) << name << " cut at " << len;
      EXPECT_EQ(r.status().code(), Status::Code::kCorruption) << r.status().ToString();
      EXPECT_NE(r.status().message().find(cut), std::string::npos) << r.status().ToString();
      if (std::string(name) == "t.png") {
        EXPECT_TRUE(r.status().message().find("truncated") != std::string::npos ||
                    r.status().message().find("runs past the end") != std::string::npos)
            << r.status().ToString();
      }
      ++checked;
    }
    EXPECT_GT(checked, 30);
  }
}

// Flipping bytes in the PNG's image data is caught by the chunk CRC / zlib.
TEST_F(ImageIoTest, CorruptedPngIsRefused) {
  std::string p = Path("c.png");
  ASSERT_TRUE(WritePng(p, Gradient(16, 12)).ok());
  auto full = ReadFileBytes(p);
  ASSERT_TRUE(full.ok());
  // Bytes 8..end: header chunk, IDAT, IEND; flip each of a spread of them.
  int refused = 0, tried = 0;
  for (size_t i = 8; i < full->size(); i += 3) {
    std::vector<uint8_t> b = *full;
    b[i] ^= 0x5a;
    WriteBytes(Path("cc.png"), b);
    auto r = ReadImage(Path("cc.png"));
    ++tried;
    if (!r.ok()) {
      ++refused;
      EXPECT_EQ(r.status().code(), Status::Code::kCorruption);
      const std::string m = r.status().message();
      EXPECT_NE(m.find("cc.png: PNG"), std::string::npos) << m;
      EXPECT_TRUE(m.find("CRC mismatch") != std::string::npos || m.find("runs past the end") != std::string::npos ||
                  m.find("truncated") != std::string::npos || m.find("after the PNG's IEND") != std::string::npos)
          << m;
    }
  }
  // Every chunk is CRC-protected (critical chunks: a CRC error is fatal).
  EXPECT_EQ(refused, tried);
}

TEST_F(ImageIoTest, OversizedPngHeaderIsRefusedBeforeAllocation) {
  std::string p = Path("big.png");
  ASSERT_TRUE(WritePng(p, Gradient(4, 4)).ok());
  auto b = ReadFileBytes(p);
  ASSERT_TRUE(b.ok());
  // IHDR: width at offset 16, height at 20 (big-endian); then fix the CRC.
  std::vector<uint8_t> big = *b;
  const uint8_t w[4] = {0x00, 0x10, 0x00, 0x00}, h[4] = {0x00, 0x10, 0x00, 0x00};  // 1M x 1M
  std::copy(w, w + 4, big.begin() + 16);
  std::copy(h, h + 4, big.begin() + 20);
  // CRC-32 (PNG's, not CRC-32C) over type+data of IHDR.
  uint32_t crc = 0xffffffffu;
  for (size_t i = 12; i < 29; ++i) {
    crc ^= big[i];
    for (int k = 0; k < 8; ++k) crc = (crc >> 1) ^ (0xedb88320u & (0u - (crc & 1u)));
  }
  crc ^= 0xffffffffu;
  big[29] = crc >> 24; big[30] = crc >> 16; big[31] = crc >> 8; big[32] = crc;
  WriteBytes(p, big);
  auto r = ReadImage(p);
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().code(), Status::Code::kCorruption);
  EXPECT_NE(r.status().message().find("big.png"), std::string::npos) << r.status().ToString();
}

TEST_F(ImageIoTest, CorruptedExrIsRefusedOrDecodesToRightSize) {
  std::string p = Path("c.exr");
  ASSERT_TRUE(WriteExr(p, Gradient(16, 12)).ok());
  auto full = ReadFileBytes(p);
  ASSERT_TRUE(full.ok());
  // EXR has no checksums: a flipped pixel byte may decode to other pixels. What
  // must hold: no crash, and either a clear Corruption or an image of sane size.
  int refused = 0;
  for (size_t i = 4; i < full->size(); i += 2) {
    std::vector<uint8_t> b = *full;
    b[i] ^= 0xff;
    WriteBytes(Path("cc.exr"), b);
    auto r = ReadImage(Path("cc.exr"));
    if (!r.ok()) {
      ++refused;
      EXPECT_EQ(r.status().code(), Status::Code::kCorruption) << i << " " << r.status().ToString();
      EXPECT_NE(r.status().message().find("cc.exr"), std::string::npos);
    } else {
      EXPECT_LE(r->pixel_count(), static_cast<size_t>(kMaxImagePixels));
    }
  }
  EXPECT_GT(refused, 0);
  // The header's version/flags field damaged: refused.
  std::vector<uint8_t> b = *full;
  b[4] = 0x7f;
  WriteBytes(Path("v.exr"), b);
  auto r = ReadImage(Path("v.exr"));
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("v.exr: damaged EXR file"), std::string::npos) << r.status().ToString();
}

}  // namespace
}  // namespace lf
