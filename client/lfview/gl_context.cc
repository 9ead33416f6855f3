#include "client/lfview/gl_context.h"

#include <cstdio>

#include <epoxy/egl.h>
#include <epoxy/gl.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

namespace lf::view {
namespace {

std::string EglError(const char* what) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "%s failed (EGL error 0x%04x)", what, static_cast<unsigned>(eglGetError()));
  return buf;
}

int g_glfw_users = 0;
std::string g_glfw_error;

void GlfwErrorCallback(int code, const char* text) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "GLFW error 0x%05x: ", code);
  g_glfw_error = std::string(buf) + (text ? text : "");
}

}  // namespace

StatusOr<std::unique_ptr<GlContext>> GlContext::CreateHeadless() {
  if (!epoxy_has_egl()) return Status::Unavailable("EGL: libEGL is not available");
  const char* client_ext = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  EGLDisplay dpy = EGL_NO_DISPLAY;
  if (client_ext && epoxy_has_egl_extension(EGL_NO_DISPLAY, "EGL_MESA_platform_surfaceless")) {
    dpy = eglGetPlatformDisplayEXT(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
  }
  if (dpy == EGL_NO_DISPLAY) {
    return Status::Unavailable("EGL: no surfaceless platform (EGL_MESA_platform_surfaceless missing)");
  }
  EGLint major = 0, minor = 0;
  if (!eglInitialize(dpy, &major, &minor)) return Status::Unavailable("EGL: " + EglError("eglInitialize"));
  auto fail = [&](const std::string& m) -> Status {
    eglTerminate(dpy);
    return Status::Unavailable("EGL: " + m);
  };
  if (!epoxy_has_egl_extension(dpy, "EGL_KHR_surfaceless_context")) {
    return fail("EGL_KHR_surfaceless_context missing");
  }
  if (!eglBindAPI(EGL_OPENGL_API)) return fail(EglError("eglBindAPI(EGL_OPENGL_API)"));
  // No config needed: we never make an EGL surface.
  EGLConfig config = EGL_NO_CONFIG_KHR;
  if (!epoxy_has_egl_extension(dpy, "EGL_KHR_no_config_context") &&
      !epoxy_has_egl_extension(dpy, "EGL_MESA_configless_context")) {
    const EGLint attrs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_NONE};
    EGLint n = 0;
    if (!eglChooseConfig(dpy, attrs, &config, 1, &n) || n < 1) return fail("no OpenGL-capable config");
  }
  const EGLint ctx_attrs[] = {EGL_CONTEXT_MAJOR_VERSION, 3, EGL_CONTEXT_MINOR_VERSION, 3,
                              EGL_CONTEXT_OPENGL_PROFILE_MASK, EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
  EGLContext ctx = eglCreateContext(dpy, config, EGL_NO_CONTEXT, ctx_attrs);
  if (ctx == EGL_NO_CONTEXT) return fail(EglError("eglCreateContext(OpenGL 3.3 core)"));
  if (!eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) {
    eglDestroyContext(dpy, ctx);
    return fail(EglError("eglMakeCurrent(surfaceless)"));
  }
  std::unique_ptr<GlContext> c(new GlContext());
  c->backend_ = GlBackend::kEglSurfaceless;
  c->egl_display_ = dpy;
  c->egl_context_ = ctx;
  if (epoxy_gl_version() < 33) {
    return Status::Unavailable("EGL: context is OpenGL " + std::to_string(epoxy_gl_version()) + ", need 3.3");
  }
  return c;
}

StatusOr<std::unique_ptr<GlContext>> GlContext::CreateWindow(int width, int height, const std::string& title,
                                                             bool visible) {
  glfwSetErrorCallback(GlfwErrorCallback);
  if (g_glfw_users == 0) {
    g_glfw_error.clear();
    if (!glfwInit()) {
      return Status::Unavailable("GLFW cannot start (no display? set DISPLAY or use --headless): " +
                                 g_glfw_error);
    }
  }
  ++g_glfw_users;
  glfwDefaultWindowHints();
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_VISIBLE, visible ? GLFW_TRUE : GLFW_FALSE);
  glfwWindowHint(GLFW_DOUBLEBUFFER, GLFW_TRUE);
  GLFWwindow* w = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
  if (!w) {
    if (--g_glfw_users == 0) glfwTerminate();
    return Status::Unavailable("GLFW cannot create an OpenGL 3.3 core window: " + g_glfw_error);
  }
  glfwMakeContextCurrent(w);
  glfwSwapInterval(0);  // the frame-rate controller paces frames, not vsync
  std::unique_ptr<GlContext> c(new GlContext());
  c->backend_ = GlBackend::kGlfwWindow;
  c->window_ = w;
  return c;
}

GlContext::~GlContext() {
  if (window_) {
    glfwDestroyWindow(window_);
    if (--g_glfw_users == 0) glfwTerminate();
  }
  if (egl_display_) {
    auto dpy = static_cast<EGLDisplay>(egl_display_);
    eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
    if (egl_context_) eglDestroyContext(dpy, static_cast<EGLContext>(egl_context_));
    eglTerminate(dpy);
  }
}

std::string GlContext::Describe() const {
  auto s = [](GLenum e) {
    const GLubyte* v = glGetString(e);
    return v ? std::string(reinterpret_cast<const char*>(v)) : std::string("?");
  };
  return s(GL_RENDERER) + "; " + s(GL_VERSION);
}

bool GlContext::ShouldClose() const { return window_ && glfwWindowShouldClose(window_); }
void GlContext::PollEvents() { if (window_) glfwPollEvents(); }
void GlContext::SwapBuffers() { if (window_) glfwSwapBuffers(window_); }
void GlContext::SetTitle(const std::string& title) { if (window_) glfwSetWindowTitle(window_, title.c_str()); }
void GlContext::FramebufferSize(int* width, int* height) const {
  *width = *height = 0;
  if (window_) glfwGetFramebufferSize(window_, width, height);
}

}  // namespace lf::view
