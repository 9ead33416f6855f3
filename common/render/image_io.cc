// PNG through libpng's simplified API (in memory), EXR through OpenEXR's RGBA
// interface over in-memory streams; the bytes go to disk with WriteFileAtomic.
#include "common/render/image_io.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cstring>
#include <exception>
#include <limits>

#include <png.h>
#include <zlib.h>

#include <OpenEXR/ImfArray.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfRgbaFile.h>
#include <OpenEXR/ImfCompression.h>
#include <Iex.h>

#include "common/util/file.h"

namespace lf {
namespace {

std::string LowerExtension(const std::string& path) {
  size_t dot = path.find_last_of('.');
  size_t slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return "";
  std::string ext = path.substr(dot);
  for (char& c : ext) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return ext;
}

Status CheckWritable(const std::string& path, const Image& img) {
  if (img.width <= 0 || img.height <= 0)
    return Status::InvalidArgument(path + ": cannot write an empty image (" + std::to_string(img.width) +
                                   "x" + std::to_string(img.height) + ")");
  if (img.rgb.size() != img.pixel_count() * 3)
    return Status::InvalidArgument(path + ": image buffer holds " + std::to_string(img.rgb.size()) +
                                   " floats, expected " + std::to_string(img.pixel_count() * 3));
  return Status::Ok();
}

// Table for 8-bit sRGB code -> linear.
const std::array<float, 256>& SrgbTable() {
  static const std::array<float, 256> table = [] {
    std::array<float, 256> t{};
    for (int i = 0; i < 256; ++i) t[i] = SrgbToLinear(i / 255.0f);
    return t;
  }();
  return table;
}

Status EncodePng(const std::string& path, int width, int height, const uint8_t* rgb) {
  png_image image;
  std::memset(&image, 0, sizeof(image));
  image.version = PNG_IMAGE_VERSION;
  image.width = static_cast<png_uint_32>(width);
  image.height = static_cast<png_uint_32>(height);
  image.format = PNG_FORMAT_RGB;
  png_alloc_size_t size = 0;
  if (!png_image_write_to_memory(&image, nullptr, &size, 0, rgb, 0, nullptr))
    return Status::Internal(path + ": PNG encoding failed: " + image.message);
  std::vector<uint8_t> bytes(size);
  if (!png_image_write_to_memory(&image, bytes.data(), &size, 0, rgb, 0, nullptr))
    return Status::Internal(path + ": PNG encoding failed: " + image.message);
  bytes.resize(size);
  return WriteFileAtomic(path, bytes);
}

// ---- OpenEXR in-memory streams ---------------------------------------------

class MemOStream : public Imf::OStream {
 public:
  explicit MemOStream(const std::string& name) : Imf::OStream(name.c_str()) {}
  void write(const char c[], int n) override {
    if (pos_ + n > buf_.size()) buf_.resize(pos_ + n);
    std::memcpy(buf_.data() + pos_, c, n);
    pos_ += n;
  }
  uint64_t tellp() override { return pos_; }
  void seekp(uint64_t pos) override { pos_ = pos; }
  std::vector<uint8_t>& bytes() { return buf_; }

 private:
  std::vector<uint8_t> buf_;
  uint64_t pos_ = 0;
};

class MemIStream : public Imf::IStream {
 public:
  MemIStream(const std::string& name, const std::vector<uint8_t>& b) : Imf::IStream(name.c_str()), b_(b) {}
  bool read(char c[], int n) override {
    if (n < 0 || pos_ > b_.size() || b_.size() - pos_ < static_cast<uint64_t>(n))
      throw IEX_NAMESPACE::InputExc("unexpected end of file");
    std::memcpy(c, b_.data() + pos_, n);
    pos_ += n;
    return pos_ < b_.size();
  }
  uint64_t tellg() override { return pos_; }
  void seekg(uint64_t pos) override { pos_ = pos; }

 private:
  const std::vector<uint8_t>& b_;
  uint64_t pos_ = 0;
};

uint32_t Be32(const uint8_t* p) {
  return (uint32_t{p[0]} << 24) | (uint32_t{p[1]} << 16) | (uint32_t{p[2]} << 8) | p[3];
}

// Walks the chunk list before decoding: every chunk's length inside the file,
// every CRC right (libpng only warns on ancillary chunks), IEND last. So a
// truncated or bit-flipped file is refused with the chunk named.
Status CheckPngChunks(const std::string& path, const std::vector<uint8_t>& bytes) {
  size_t pos = 8;
  int index = 0;
  while (true) {
    if (bytes.size() - pos < 12)
      return Status::Corruption(path + ": PNG truncated at byte " + std::to_string(pos) + " (no IEND chunk)");
    uint32_t len = Be32(&bytes[pos]);
    std::string type(reinterpret_cast<const char*>(&bytes[pos + 4]), 4);
    for (char& c : type)
      if (c < 32 || c > 126) c = '?';
    if (len > bytes.size() - pos - 12)
      return Status::Corruption(path + ": PNG chunk " + std::to_string(index) + " (" + type + ") of " +
                                std::to_string(len) + " bytes runs past the end of the file");
    uint32_t want = Be32(&bytes[pos + 8 + len]);
    uint32_t got = static_cast<uint32_t>(crc32(crc32(0L, Z_NULL, 0), &bytes[pos + 4], len + 4));
    if (want != got)
      return Status::Corruption(path + ": PNG chunk " + std::to_string(index) + " (" + type + ") CRC mismatch");
    pos += 12 + len;
    ++index;
    if (type == "IEND") {
      if (pos != bytes.size())
        return Status::Corruption(path + ": " + std::to_string(bytes.size() - pos) + " bytes after the PNG's IEND");
      return Status::Ok();
    }
  }
}

StatusOr<Image> DecodePng(const std::string& path, const std::vector<uint8_t>& bytes) {
  LF_RETURN_IF_ERROR(CheckPngChunks(path, bytes));
  png_image image;
  std::memset(&image, 0, sizeof(image));
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&image, bytes.data(), bytes.size()))
    return Status::Corruption(path + ": bad PNG header: " + image.message);
  long long pixels = static_cast<long long>(image.width) * image.height;
  if (image.width == 0 || image.height == 0 || pixels > kMaxImagePixels) {
    png_image_free(&image);
    return Status::Corruption(path + ": PNG size " + std::to_string(image.width) + "x" +
                              std::to_string(image.height) + " is out of range");
  }
  image.format = PNG_FORMAT_RGB;
  std::vector<uint8_t> rgb8(static_cast<size_t>(pixels) * 3);
  if (!png_image_finish_read(&image, nullptr, rgb8.data(), 0, nullptr)) {
    std::string msg = image.message;
    png_image_free(&image);
    return Status::Corruption(path + ": damaged PNG data: " + msg);
  }
  Image out(static_cast<int>(image.width), static_cast<int>(image.height));
  const auto& table = SrgbTable();
  for (size_t i = 0; i < rgb8.size(); ++i) out.rgb[i] = table[rgb8[i]];
  return out;
}

// Whether an EXR data window of w x h pixels fits a file of `file_bytes`:
// beyond the absolute cap, a window cannot hold more pixels than the file's
// bytes could expand to (no EXR compression beats ~1000:1 on 6-byte pixels).
bool ExrWindowFits(long long w, long long h, size_t file_bytes) {
  return w > 0 && h > 0 && w * h <= kMaxImagePixels && w * h <= 1100LL * static_cast<long long>(file_bytes) + 4096;
}
std::string ExrWindowText(long long w, long long h, size_t file_bytes) {
  return "data window " + std::to_string(w) + "x" + std::to_string(h) + " is out of range for a " +
         std::to_string(file_bytes) + "-byte file";
}

// Walks the EXR header's attributes (name, type, int32 size, value) before
// OpenEXR parses it: OpenEXR 3.1 allocates an attribute's declared size before
// reading it (a 441-byte file declaring 1.6 GB took 1.6 GB and 5 s), so every
// size must fit in the file; and it sizes its line buffers from the data
// window when the file is opened (a 468-byte file declaring a 16,777,233-pixel
// line took 237 MB), so every data window is checked here too. Multi-part
// files have several headers.
Status CheckExrHeaders(const std::string& path, const std::vector<uint8_t>& bytes) {
  auto bad = [&](const std::string& what) { return Status::Corruption(path + ": damaged EXR header: " + what); };
  if (bytes.size() < 8) return bad("truncated");
  const bool multipart = (bytes[5] & 0x10) != 0;  // version field bit 12
  size_t pos = 8;
  auto cstr = [&](std::string* out) {
    const void* end = std::memchr(bytes.data() + pos, 0, bytes.size() - pos);
    if (end == nullptr) return false;
    size_t n = static_cast<const uint8_t*>(end) - (bytes.data() + pos);
    out->assign(reinterpret_cast<const char*>(bytes.data() + pos), n);
    pos += n + 1;
    return true;
  };
  for (;;) {
    bool empty_header = true;
    for (;;) {
      std::string name, type;
      if (!cstr(&name)) return bad("truncated attribute name");
      if (name.empty()) break;
      empty_header = false;
      if (!cstr(&type) || bytes.size() - pos < 4) return bad("attribute '" + name + "' is truncated");
      const uint8_t* q = bytes.data() + pos;  // little-endian int32
      const uint32_t size = uint32_t{q[0]} | (uint32_t{q[1]} << 8) | (uint32_t{q[2]} << 16) | (uint32_t{q[3]} << 24);
      pos += 4;
      if (size > bytes.size() - pos)
        return bad("attribute '" + name + "' of " + std::to_string(size) + " bytes runs past the end of the file");
      if (name == "dataWindow" && type == "box2i" && size == 16) {
        int32_t box[4];  // xMin, yMin, xMax, yMax, little-endian
        for (int k = 0; k < 4; ++k) {
          const uint8_t* b = bytes.data() + pos + 4 * k;
          box[k] = static_cast<int32_t>(uint32_t{b[0]} | (uint32_t{b[1]} << 8) | (uint32_t{b[2]} << 16) |
                                        (uint32_t{b[3]} << 24));
        }
        const long long w = int64_t{box[2]} - box[0] + 1, h = int64_t{box[3]} - box[1] + 1;
        if (!ExrWindowFits(w, h, bytes.size())) return bad(ExrWindowText(w, h, bytes.size()));
      }
      pos += size;
    }
    if (!multipart || empty_header) return Status::Ok();
  }
}

StatusOr<Image> DecodeExr(const std::string& path, const std::vector<uint8_t>& bytes) {
  try {
    LF_RETURN_IF_ERROR(CheckExrHeaders(path, bytes));
    MemIStream stream(path, bytes);
    Imf::RgbaInputFile file(stream);
    Imath::Box2i dw = file.dataWindow();
    long long w = static_cast<long long>(dw.max.x) - dw.min.x + 1;
    long long h = static_cast<long long>(dw.max.y) - dw.min.y + 1;
    if (!ExrWindowFits(w, h, bytes.size()))
      return Status::Corruption(path + ": EXR " + ExrWindowText(w, h, bytes.size()));
    Imf::Array2D<Imf::Rgba> px(h, w);
    file.setFrameBuffer(&px[0][0] - dw.min.x - static_cast<long long>(dw.min.y) * w, 1, w);
    file.readPixels(dw.min.y, dw.max.y);
    Imf::RgbaChannels ch = file.channels();
    bool grey = (ch & Imf::WRITE_Y) && !(ch & (Imf::WRITE_R | Imf::WRITE_G | Imf::WRITE_B));
    Image out(static_cast<int>(w), static_cast<int>(h));
    for (long long y = 0; y < h; ++y) {
      for (long long x = 0; x < w; ++x) {
        const Imf::Rgba& p = px[y][x];
        float* o = out.at(static_cast<int>(x), static_cast<int>(y));
        if (grey) {
          o[0] = o[1] = o[2] = static_cast<float>(p.r);  // RgbaInputFile puts Y in r, g, b
        } else {
          o[0] = p.r; o[1] = p.g; o[2] = p.b;
        }
      }
    }
    return out;
  } catch (const std::exception& e) {
    return Status::Corruption(path + ": damaged EXR file: " + e.what());
  }
}

}  // namespace

Status WritePng(const std::string& path, const Image& img) {
  LF_RETURN_IF_ERROR(CheckWritable(path, img));
  std::vector<uint8_t> rgb8(img.rgb.size());
  for (size_t i = 0; i < rgb8.size(); ++i) rgb8[i] = LinearToSrgb8(img.rgb[i]);
  return EncodePng(path, img.width, img.height, rgb8.data());
}

Status WritePng8(const std::string& path, const Image8& img) {
  if (img.width <= 0 || img.height <= 0 || img.rgb.size() != static_cast<size_t>(img.width) * img.height * 3)
    return Status::InvalidArgument(path + ": cannot write an empty or inconsistent 8-bit image");
  return EncodePng(path, img.width, img.height, img.rgb.data());
}

Status WriteExr(const std::string& path, const Image& img) {
  LF_RETURN_IF_ERROR(CheckWritable(path, img));
  std::vector<Imf::Rgba> px(img.pixel_count());
  for (size_t i = 0; i < px.size(); ++i)
    px[i] = Imf::Rgba(img.rgb[3 * i], img.rgb[3 * i + 1], img.rgb[3 * i + 2], 1.0f);
  MemOStream stream(path);
  try {
    Imf::Header header(img.width, img.height);
    header.compression() = Imf::ZIP_COMPRESSION;
    Imf::RgbaOutputFile file(stream, header, Imf::WRITE_RGB);
    file.setFrameBuffer(px.data(), 1, img.width);
    file.writePixels(img.height);
  } catch (const std::exception& e) {
    return Status::Internal(path + ": EXR encoding failed: " + e.what());
  }
  return WriteFileAtomic(path, stream.bytes());
}

Status WriteImage(const std::string& path, const Image& img) {
  std::string ext = LowerExtension(path);
  if (ext == ".png") return WritePng(path, img);
  if (ext == ".exr") return WriteExr(path, img);
  return Status::InvalidArgument(path + ": unknown image extension '" + ext + "' (use .png or .exr)");
}

StatusOr<Image> ReadImage(const std::string& path) {
  LF_ASSIGN_OR_RETURN(std::vector<uint8_t> bytes, ReadFileBytes(path));
  static const uint8_t kPngMagic[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  static const uint8_t kExrMagic[4] = {0x76, 0x2f, 0x31, 0x01};
  if (bytes.size() >= 8 && std::memcmp(bytes.data(), kPngMagic, 8) == 0) return DecodePng(path, bytes);
  if (bytes.size() >= 4 && std::memcmp(bytes.data(), kExrMagic, 4) == 0) return DecodeExr(path, bytes);
  if (bytes.empty()) return Status::Corruption(path + ": empty file, not an image");
  return Status::InvalidArgument(path + ": not a PNG or OpenEXR file (unknown magic bytes)");
}

}  // namespace lf
