// Small OpenGL helpers for the viewer: shader programs, an offscreen render
// target read back as an lf::Image, textures from lf::Image, a full-screen
// blit, and the text overlay. REQUIRES: a current GL 3.3 core context.
//
// Row order: lf::Image rows go top first; GL framebuffers bottom first. The
// readbacks here return top-first images; UploadImage() stores an lf::Image
// as-is, so sampling it with v = 0 at the top (Blitter's flip_y) shows it
// upright.
#pragma once

#include <string>

#include <epoxy/gl.h>

#include "client/lfview/bitmap_font.h"
#include "common/render/image.h"
#include "common/util/status.h"

namespace lf::view {

// Compiles and links; InvalidArgument with the driver's log (and `name`) on error.
StatusOr<GLuint> BuildProgram(const char* name, const char* vertex_src, const char* fragment_src);
// The first pending GL error as a Status naming `where`, or OK.
Status CheckGl(const char* where);

// An RGBA32F colour texture plus a 24-bit depth buffer: the scene is drawn here
// in linear light on both paths (window and headless).
class RenderTarget {
 public:
  RenderTarget() = default;
  ~RenderTarget();
  RenderTarget(const RenderTarget&) = delete;
  RenderTarget& operator=(const RenderTarget&) = delete;

  Status Resize(int width, int height);  // no-op when unchanged
  void Bind() const;                      // binds the FBO and sets the viewport
  int width() const { return width_; }
  int height() const { return height_; }
  GLuint color_texture() const { return color_; }
  // The linear colour, top row first.
  Image ReadLinear() const;

 private:
  void Release();
  int width_ = 0, height_ = 0;
  GLuint fbo_ = 0, color_ = 0, depth_ = 0;
};

// Reads the bound draw framebuffer's back buffer (RGB8, sRGB-encoded as shown)
// as a linear image, top row first.
Image ReadBackBufferSrgb(int width, int height);

// An RGB float texture holding an lf::Image (linear), re-uploaded on demand.
class ImageTexture {
 public:
  ImageTexture() = default;
  ~ImageTexture();
  ImageTexture(const ImageTexture&) = delete;
  ImageTexture& operator=(const ImageTexture&) = delete;
  // GL_NEAREST when `nearest`, else GL_LINEAR. The texture's storage only
  // grows (an image smaller than it goes into its top-left corner), so a size
  // that changes every frame costs no reallocation.
  void Upload(const Image& img, bool nearest);
  GLuint id() const { return tex_; }
  int width() const { return w_; }    // of the last image
  int height() const { return h_; }
  // The last image's share of the storage, for Blitter::Draw's uv_scale.
  float u_scale() const { return cap_w_ ? static_cast<float>(w_) / cap_w_ : 1.0f; }
  float v_scale() const { return cap_h_ ? static_cast<float>(h_) / cap_h_ : 1.0f; }

 private:
  GLuint tex_ = 0;
  int w_ = 0, h_ = 0, cap_w_ = 0, cap_h_ = 0;
};

// Draws a texture over the whole viewport with one triangle.
class Blitter {
 public:
  Blitter() = default;
  ~Blitter();
  Blitter(const Blitter&) = delete;
  Blitter& operator=(const Blitter&) = delete;
  Status Init();
  // encode_srgb: write sRGB-encoded values (for a non-sRGB default framebuffer);
  // flip_y: the texture's first row is the top (an lf::Image upload).
  // uv_scale: the part of the texture that holds the image (ImageTexture's
  // u_scale/v_scale); sampling is clamped half a texel inside it.
  void Draw(GLuint texture, bool encode_srgb, bool flip_y, float u_scale = 1.0f, float v_scale = 1.0f) const;

 private:
  GLuint program_ = 0, vao_ = 0;
  GLint loc_tex_ = -1, loc_srgb_ = -1, loc_flip_ = -1, loc_scale_ = -1;
};

// A buffer texture of RGBA32F texels (GL_TEXTURE_BUFFER), read in shaders
// with texelFetch(samplerBuffer, i). Storage only grows (doubling), so
// uploads of similar size every frame reallocate nothing.
class TextureBuffer {
 public:
  TextureBuffer() = default;
  ~TextureBuffer();
  TextureBuffer(const TextureBuffer&) = delete;
  TextureBuffer& operator=(const TextureBuffer&) = delete;
  // `floats` is a multiple of 4 (one texel = 4 floats); 0 uploads nothing.
  void Upload(const float* data, size_t floats);
  // Binds the texture to texture unit `unit`.
  void Bind(int unit) const;
  // GL_MAX_TEXTURE_BUFFER_SIZE (texels).
  static long long MaxTexels();

 private:
  GLuint buf_ = 0, tex_ = 0;
  size_t cap_ = 0;  // floats
};

// Text lines in a translucent box at the top-left corner of the viewport.
class TextOverlay {
 public:
  TextOverlay() = default;
  ~TextOverlay();
  TextOverlay(const TextOverlay&) = delete;
  TextOverlay& operator=(const TextOverlay&) = delete;
  Status Init();
  void Draw(const std::vector<std::string>& lines, int viewport_w, int viewport_h, int scale = 2);

 private:
  GLuint program_ = 0, vao_ = 0, tex_ = 0;
  GLint loc_rect_ = -1, loc_tex_ = -1;
};

}  // namespace lf::view
