// placeholder main while the viewer is assembled
#include <cstdio>
#include "client/lfview/gl_context.h"
#include "client/lfview/gl_util.h"
#include "common/render/image_io.h"
int main(int argc, char** argv) {
  auto ctx = argc > 1 ? lf::view::GlContext::CreateWindow(320, 240, "t") : lf::view::GlContext::CreateHeadless();
  if (!ctx.ok()) { std::fprintf(stderr, "%s\n", ctx.status().ToString().c_str()); return 1; }
  std::printf("%s %s\n", (*ctx)->backend_name(), (*ctx)->Describe().c_str());
  lf::view::RenderTarget rt;
  auto s = rt.Resize(320, 240);
  if (!s.ok()) { std::fprintf(stderr, "%s\n", s.ToString().c_str()); return 1; }
  rt.Bind();
  glClearColor(0.2f, 0.5f, 0.8f, 1);
  glClear(GL_COLOR_BUFFER_BIT);
  lf::view::TextOverlay ov; s = ov.Init();
  if (!s.ok()) { std::fprintf(stderr, "%s\n", s.ToString().c_str()); return 1; }
  ov.Draw({"LEVELS 3/5  BYTES 12345", "fps 29.9 depth 2.35 kernel linear"}, 320, 240);
  auto img = rt.ReadLinear();
  s = lf::WriteImage("/tmp/lfview_t.png", img);
  std::printf("%s\n", s.ToString().c_str());
  return 0;
}
