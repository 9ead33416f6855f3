#include "client/lfview/gl_util.h"

#include <algorithm>
#include <cstdio>
#include <optional>
#include <string>
#include <vector>

namespace lf::view {
namespace {

// Whether a shader compiled or a program linked (`status`: GL_COMPILE_STATUS
// or GL_LINK_STATUS): nullopt if it did, else its info log. `get_iv` and
// `get_log` are glGetShaderiv and glGetShaderInfoLog, or glGetProgramiv and
// glGetProgramInfoLog.
template <class GetIv, class GetLog>
std::optional<std::string> FailureLog(GLuint object, GLenum status, GetIv get_iv, GetLog get_log) {
  GLint ok = 0;
  get_iv(object, status, &ok);
  if (ok) return std::nullopt;
  GLint len = 0;
  get_iv(object, GL_INFO_LOG_LENGTH, &len);
  std::string log(static_cast<size_t>(std::max(len, 1)), '\0');
  get_log(object, len, nullptr, log.data());
  return log;
}

StatusOr<GLuint> Compile(const char* name, GLenum type, const char* src) {
  GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  if (auto log = FailureLog(s, GL_COMPILE_STATUS, glGetShaderiv, glGetShaderInfoLog)) {
    glDeleteShader(s);
    return Status::InvalidArgument(std::string("shader '") + name + "' (" +
                                   (type == GL_VERTEX_SHADER ? "vertex" : "fragment") +
                                   ") does not compile: " + *log);
  }
  return s;
}

constexpr const char* kBlitVs = R"(#version 330 core
out vec2 uv;
void main() {
  vec2 p = vec2((gl_VertexID == 1) ? 3.0 : -1.0, (gl_VertexID == 2) ? 3.0 : -1.0);
  uv = 0.5 * (p + 1.0);
  gl_Position = vec4(p, 0.0, 1.0);
})";

constexpr const char* kBlitFs = R"(#version 330 core
in vec2 uv;
out vec4 color;
uniform sampler2D tex;
uniform int encode_srgb;
uniform int flip_y;
uniform vec2 uv_scale;
vec3 ToSrgb(vec3 c) {
  c = clamp(c, 0.0, 1.0);
  return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(vec3(0.0031308), c));
}
void main() {
  vec2 t = flip_y != 0 ? vec2(uv.x, 1.0 - uv.y) : uv;
  vec2 half_texel = 0.5 / vec2(textureSize(tex, 0));
  t = clamp(t * uv_scale, half_texel, uv_scale - half_texel);
  vec3 c = texture(tex, t).rgb;
  color = vec4(encode_srgb != 0 ? ToSrgb(c) : c, 1.0);
})";

constexpr const char* kTextVs = R"(#version 330 core
uniform vec4 rect;  // x0, y0, x1, y1 in NDC
out vec2 uv;
void main() {
  vec2 c = vec2((gl_VertexID & 1) != 0 ? 1.0 : 0.0, (gl_VertexID & 2) != 0 ? 1.0 : 0.0);
  uv = vec2(c.x, 1.0 - c.y);
  gl_Position = vec4(mix(rect.xy, rect.zw, c), 0.0, 1.0);
})";

constexpr const char* kTextFs = R"(#version 330 core
in vec2 uv;
out vec4 color;
uniform sampler2D tex;
void main() {
  float ink = texture(tex, uv).r;
  color = mix(vec4(0.0, 0.0, 0.0, 0.6), vec4(1.0, 1.0, 0.85, 1.0), ink);
})";

}  // namespace

StatusOr<GLuint> BuildProgram(const char* name, const char* vertex_src, const char* fragment_src) {
  LF_ASSIGN_OR_RETURN(GLuint vs, Compile(name, GL_VERTEX_SHADER, vertex_src));
  auto fs_or = Compile(name, GL_FRAGMENT_SHADER, fragment_src);
  if (!fs_or.ok()) {
    glDeleteShader(vs);
    return fs_or.status();
  }
  GLuint fs = *fs_or;
  GLuint p = glCreateProgram();
  glAttachShader(p, vs);
  glAttachShader(p, fs);
  glLinkProgram(p);
  glDeleteShader(vs);
  glDeleteShader(fs);
  if (auto log = FailureLog(p, GL_LINK_STATUS, glGetProgramiv, glGetProgramInfoLog)) {
    glDeleteProgram(p);
    return Status::InvalidArgument(std::string("program '") + name + "' does not link: " + *log);
  }
  return p;
}

Status CheckGl(const char* where) {
  GLenum e = glGetError();
  if (e == GL_NO_ERROR) return Status::Ok();
  char buf[32];
  std::snprintf(buf, sizeof buf, "0x%04x", e);
  while (glGetError() != GL_NO_ERROR) {
  }
  return Status::Internal(std::string("OpenGL error ") + buf + " in " + where);
}

// ---- RenderTarget ------------------------------------------------------------

RenderTarget::~RenderTarget() { Release(); }

void RenderTarget::Release() {
  if (fbo_) glDeleteFramebuffers(1, &fbo_);
  if (color_) glDeleteTextures(1, &color_);
  if (depth_) glDeleteRenderbuffers(1, &depth_);
  fbo_ = color_ = depth_ = 0;
  width_ = height_ = 0;
}

Status RenderTarget::Resize(int width, int height) {
  if (width == width_ && height == height_ && fbo_) return Status::Ok();
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384) {
    return Status::InvalidArgument("render target size " + std::to_string(width) + "x" +
                                   std::to_string(height) + " out of range");
  }
  Release();
  glGenTextures(1, &color_);
  glBindTexture(GL_TEXTURE_2D, color_);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA32F, width, height, 0, GL_RGBA, GL_FLOAT, nullptr);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  glGenRenderbuffers(1, &depth_);
  glBindRenderbuffer(GL_RENDERBUFFER, depth_);
  glRenderbufferStorage(GL_RENDERBUFFER, GL_DEPTH_COMPONENT24, width, height);
  glGenFramebuffers(1, &fbo_);
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glFramebufferTexture2D(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_TEXTURE_2D, color_, 0);
  glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_ATTACHMENT, GL_RENDERBUFFER, depth_);
  GLenum st = glCheckFramebufferStatus(GL_FRAMEBUFFER);
  if (st != GL_FRAMEBUFFER_COMPLETE) {
    Release();
    char buf[16];
    std::snprintf(buf, sizeof buf, "0x%04x", st);
    return Status::Unavailable(std::string("RGBA32F framebuffer incomplete: ") + buf);
  }
  width_ = width;
  height_ = height;
  return CheckGl("RenderTarget::Resize");
}

void RenderTarget::Bind() const {
  glBindFramebuffer(GL_FRAMEBUFFER, fbo_);
  glViewport(0, 0, width_, height_);
}

Image RenderTarget::ReadLinear() const {
  Image img(width_, height_);
  if (!fbo_) return img;
  std::vector<float> rgba(static_cast<size_t>(width_) * height_ * 4);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, fbo_);
  glReadBuffer(GL_COLOR_ATTACHMENT0);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width_, height_, GL_RGBA, GL_FLOAT, rgba.data());
  for (int y = 0; y < height_; ++y) {
    const float* src = &rgba[static_cast<size_t>(height_ - 1 - y) * width_ * 4];
    for (int x = 0; x < width_; ++x) img.set(x, y, src[4 * x], src[4 * x + 1], src[4 * x + 2]);
  }
  return img;
}

Image ReadBackBufferSrgb(int width, int height) {
  Image img(width, height);
  std::vector<uint8_t> rgb(static_cast<size_t>(width) * height * 3);
  glBindFramebuffer(GL_READ_FRAMEBUFFER, 0);
  glReadBuffer(GL_BACK);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadPixels(0, 0, width, height, GL_RGB, GL_UNSIGNED_BYTE, rgb.data());
  float lut[256];
  for (int i = 0; i < 256; ++i) lut[i] = SrgbToLinear(i / 255.0f);
  for (int y = 0; y < height; ++y) {
    const uint8_t* src = &rgb[static_cast<size_t>(height - 1 - y) * width * 3];
    for (int x = 0; x < width; ++x) img.set(x, y, lut[src[3 * x]], lut[src[3 * x + 1]], lut[src[3 * x + 2]]);
  }
  return img;
}

// ---- ImageTexture ------------------------------------------------------------

ImageTexture::~ImageTexture() {
  if (tex_) glDeleteTextures(1, &tex_);
}

void ImageTexture::Upload(const Image& img, bool nearest) {
  if (!tex_) glGenTextures(1, &tex_);
  glBindTexture(GL_TEXTURE_2D, tex_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  if (img.width > cap_w_ || img.height > cap_h_) {
    cap_w_ = std::max(cap_w_, img.width);
    cap_h_ = std::max(cap_h_, img.height);
    glTexImage2D(GL_TEXTURE_2D, 0, GL_RGB32F, cap_w_, cap_h_, 0, GL_RGB, GL_FLOAT, nullptr);
  }
  glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, img.width, img.height, GL_RGB, GL_FLOAT, img.rgb.data());
  w_ = img.width;
  h_ = img.height;
  GLint f = nearest ? GL_NEAREST : GL_LINEAR;
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, f);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, f);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
}

// ---- Blitter -----------------------------------------------------------------

Blitter::~Blitter() {
  if (program_) glDeleteProgram(program_);
  if (vao_) glDeleteVertexArrays(1, &vao_);
}

Status Blitter::Init() {
  LF_ASSIGN_OR_RETURN(program_, BuildProgram("blit", kBlitVs, kBlitFs));
  loc_tex_ = glGetUniformLocation(program_, "tex");
  loc_srgb_ = glGetUniformLocation(program_, "encode_srgb");
  loc_flip_ = glGetUniformLocation(program_, "flip_y");
  loc_scale_ = glGetUniformLocation(program_, "uv_scale");
  glGenVertexArrays(1, &vao_);
  return CheckGl("Blitter::Init");
}

void Blitter::Draw(GLuint texture, bool encode_srgb, bool flip_y, float u_scale, float v_scale) const {
  glUseProgram(program_);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, texture);
  glUniform1i(loc_tex_, 0);
  glUniform1i(loc_srgb_, encode_srgb ? 1 : 0);
  glUniform1i(loc_flip_, flip_y ? 1 : 0);
  glUniform2f(loc_scale_, u_scale, v_scale);
  glDisable(GL_DEPTH_TEST);
  glDisable(GL_BLEND);
  glBindVertexArray(vao_);
  glDrawArrays(GL_TRIANGLES, 0, 3);
}

// ---- TextOverlay -------------------------------------------------------------

TextOverlay::~TextOverlay() {
  if (program_) glDeleteProgram(program_);
  if (vao_) glDeleteVertexArrays(1, &vao_);
  if (tex_) glDeleteTextures(1, &tex_);
}

Status TextOverlay::Init() {
  LF_ASSIGN_OR_RETURN(program_, BuildProgram("text", kTextVs, kTextFs));
  loc_rect_ = glGetUniformLocation(program_, "rect");
  loc_tex_ = glGetUniformLocation(program_, "tex");
  glGenVertexArrays(1, &vao_);
  glGenTextures(1, &tex_);
  return CheckGl("TextOverlay::Init");
}

void TextOverlay::Draw(const std::vector<std::string>& lines, int vw, int vh, int scale) {
  TextMask m = RasterizeText(lines, scale);
  if (m.width == 0 || vw <= 0 || vh <= 0) return;
  glBindTexture(GL_TEXTURE_2D, tex_);
  glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
  glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, m.width, m.height, 0, GL_RED, GL_UNSIGNED_BYTE, m.alpha.data());
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
  glUseProgram(program_);
  glActiveTexture(GL_TEXTURE0);
  glUniform1i(loc_tex_, 0);
  // Pixel rectangle [8, 8 + w] x [8, 8 + h] from the top-left, in NDC.
  float x0 = -1.0f + 2.0f * 8 / vw, x1 = -1.0f + 2.0f * (8 + m.width) / vw;
  float y1 = 1.0f - 2.0f * 8 / vh, y0 = 1.0f - 2.0f * (8 + m.height) / vh;
  glUniform4f(loc_rect_, x0, y0, x1, y1);
  glDisable(GL_DEPTH_TEST);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glBindVertexArray(vao_);
  glDrawArrays(GL_TRIANGLE_STRIP, 0, 4);
  glDisable(GL_BLEND);
}

TextureBuffer::~TextureBuffer() {
  if (tex_) glDeleteTextures(1, &tex_);
  if (buf_) glDeleteBuffers(1, &buf_);
}

void TextureBuffer::Upload(const float* data, size_t floats) {
  if (floats == 0) return;
  if (!buf_) {
    glGenBuffers(1, &buf_);
    glGenTextures(1, &tex_);
  }
  glBindBuffer(GL_TEXTURE_BUFFER, buf_);
  if (floats > cap_) {
    cap_ = std::max(floats, 2 * cap_);
    glBufferData(GL_TEXTURE_BUFFER, static_cast<GLsizeiptr>(cap_ * sizeof(float)), nullptr, GL_DYNAMIC_DRAW);
    glBindTexture(GL_TEXTURE_BUFFER, tex_);
    glTexBuffer(GL_TEXTURE_BUFFER, GL_RGBA32F, buf_);
  }
  glBufferSubData(GL_TEXTURE_BUFFER, 0, static_cast<GLsizeiptr>(floats * sizeof(float)), data);
  glBindBuffer(GL_TEXTURE_BUFFER, 0);
}

void TextureBuffer::Bind(int unit) const {
  glActiveTexture(GL_TEXTURE0 + unit);
  glBindTexture(GL_TEXTURE_BUFFER, tex_);
}

long long TextureBuffer::MaxTexels() {
  GLint n = 0;
  glGetIntegerv(GL_MAX_TEXTURE_BUFFER_SIZE, &n);
  return n;
}

}  // namespace lf::view
