// An OpenGL 3.3+ core context, from one of two places:
//  - headless: EGL on Mesa's surfaceless platform (no X, no GPU needed: llvmpipe
//    gives GL 4.5 core), no default framebuffer; render into a RenderTarget;
//  - window: a GLFW window (needs a display; Xvfb works).
// GL entry points come from libepoxy, which follows whichever context is current.
#pragma once

#include <memory>
#include <string>

#include "common/util/status.h"

struct GLFWwindow;

namespace lf::view {

enum class GlBackend { kEglSurfaceless, kGlfwWindow };

class GlContext {
 public:
  ~GlContext();
  GlContext(const GlContext&) = delete;
  GlContext& operator=(const GlContext&) = delete;

  // Unavailable with EGL's reason when there is no EGL, no surfaceless platform
  // or no GL 3.3 core context.
  static StatusOr<std::unique_ptr<GlContext>> CreateHeadless();
  // Unavailable when GLFW cannot start (no display) or the window or context
  // cannot be made. `visible` false creates a hidden window.
  static StatusOr<std::unique_ptr<GlContext>> CreateWindow(int width, int height, const std::string& title,
                                                            bool visible = true);

  GlBackend backend() const { return backend_; }
  // "gl-egl" or "gl-window" (the JSON log's `renderer` values).
  const char* backend_name() const { return backend_ == GlBackend::kEglSurfaceless ? "gl-egl" : "gl-window"; }
  // GL_RENDERER and GL_VERSION, e.g. "llvmpipe (LLVM 15.0.6, 256 bits); 4.5 (Core Profile) Mesa 22.3.6".
  std::string Describe() const;

  // Window only (no-ops / false headless).
  GLFWwindow* window() const { return window_; }
  bool ShouldClose() const;
  void PollEvents();
  void SwapBuffers();
  void SetTitle(const std::string& title);
  // Framebuffer size in pixels (window), or 0 x 0 headless.
  void FramebufferSize(int* width, int* height) const;

 private:
  GlContext() = default;
  GlBackend backend_ = GlBackend::kEglSurfaceless;
  GLFWwindow* window_ = nullptr;
  void* egl_display_ = nullptr;
  void* egl_context_ = nullptr;
};

}  // namespace lf::view
