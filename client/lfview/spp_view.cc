// SPP in the viewer.
//
// GPU path (constant kernel, no depth correction): every pencil image is
// uploaded once, when its chunk arrives, into an atlas of sRGB8+alpha pages
// (alpha = stencil); a frame's pencil triangles come from the SPP helper's
// triangle setup (CollectSppTriangles) and are drawn as textured triangles,
// perspective-correct (clip w = the proxy point's camera depth), sampled
// bilinearly inside the pencil's atlas rectangle and composited over the
// model's background by the stencil coverage.
// Other kernels and depth correction: the CPU renderer's image (all cores),
// uploaded as a texture.
//
// Detail knob: depth q = L + f: pencils to level L everywhere, and the share f
// of the level-L pencils nearest the view direction refined to level L + 1.
// Cost model (the paper's): pencils in view ~ nodes(level) x frustum solid
// angle / 4 pi, times the polygons per pencil of the kernel.
#include <algorithm>
#include <cmath>
#include <memory>
#include <unordered_set>

#include "client/lfview/model_view.h"
#include "common/model/spp_model.h"
#include "common/render/frame_cost.h"
#include "common/render/render_spp.h"

namespace lf::view {
namespace {

constexpr const char* kSppVs = R"(#version 330 core
layout(location = 0) in vec4 clip;
layout(location = 1) in vec2 texel;   // atlas texel coordinates
layout(location = 2) in vec4 rect;    // pencil rectangle in the atlas, texels
out vec2 v_texel;
flat out vec4 v_rect;
void main() {
  v_texel = texel;
  v_rect = rect;
  gl_Position = clip;
})";

constexpr const char* kSppFs = R"(#version 330 core
in vec2 v_texel;
flat in vec4 v_rect;
out vec4 color;
uniform sampler2D page;
uniform vec2 page_size;
uniform vec3 background;
void main() {
  vec2 t = clamp(v_texel, v_rect.xy + 0.5, v_rect.zw - 0.5);
  vec4 c = texture(page, t / page_size);   // sRGB page: rgb arrives linear
  color = vec4(c.rgb + (1.0 - c.a) * background, 1.0);
})";

// Shelf packer over square pages.
struct Atlas {
  int page_size = 2048;
  struct Page { GLuint tex = 0; int shelf_y = 0, shelf_h = 0, x = 0; };
  std::vector<Page> pages;

  ~Atlas() {
    for (auto& p : pages) if (p.tex) glDeleteTextures(1, &p.tex);
  }
  // Places a w x h image; returns page index and the corner.
  int Place(int w, int h, int* ox, int* oy) {
    if (w > page_size || h > page_size) return -1;
    for (int attempt = 0; attempt < 2; ++attempt) {
      if (!pages.empty()) {
        Page& p = pages.back();
        if (p.x + w > page_size) { p.shelf_y += p.shelf_h; p.shelf_h = 0; p.x = 0; }
        if (p.shelf_y + h <= page_size) {
          *ox = p.x; *oy = p.shelf_y;
          p.x += w;
          p.shelf_h = std::max(p.shelf_h, h);
          return static_cast<int>(pages.size()) - 1;
        }
      }
      Page np;
      glGenTextures(1, &np.tex);
      glBindTexture(GL_TEXTURE_2D, np.tex);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_SRGB8_ALPHA8, page_size, page_size, 0, GL_RGBA, GL_UNSIGNED_BYTE, nullptr);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
      pages.push_back(np);
    }
    return -1;
  }
};

struct Slot { int page = -1; int x = 0, y = 0, w = 0, h = 0; };

class SppView final : public ModelView {
 public:
  explicit SppView(int threads) : threads_(threads) {}
  ~SppView() override {
    if (vbo_) glDeleteBuffers(1, &vbo_);
    if (vao_) glDeleteVertexArrays(1, &vao_);
    if (program_) glDeleteProgram(program_);
  }

  const char* kind_name() const override { return "spp"; }

  Status InitGl() override {
    LF_ASSIGN_OR_RETURN(program_, BuildProgram("spp-triangles", kSppVs, kSppFs));
    loc_page_ = glGetUniformLocation(program_, "page");
    loc_page_size_ = glGetUniformLocation(program_, "page_size");
    loc_bg_ = glGetUniformLocation(program_, "background");
    glGenVertexArrays(1, &vao_);
    glGenBuffers(1, &vbo_);
    glBindVertexArray(vao_);
    glBindBuffer(GL_ARRAY_BUFFER, vbo_);
    const GLsizei stride = sizeof(float) * 10;
    glEnableVertexAttribArray(0);
    glVertexAttribPointer(0, 4, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(0));
    glEnableVertexAttribArray(1);
    glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(sizeof(float) * 4));
    glEnableVertexAttribArray(2);
    glVertexAttribPointer(2, 4, GL_FLOAT, GL_FALSE, stride, reinterpret_cast<void*>(sizeof(float) * 6));
    glBindVertexArray(0);
    LF_RETURN_IF_ERROR(blitter_.Init());
    gl_ = true;
    return CheckGl("SppView::InitGl");
  }

  StatusOr<bool> Update(const client::PartialModel& pm, uint32_t chunk_limit, bool) override {
    if (!model_) {
      LF_ASSIGN_OR_RETURN(model::SppModel m, model::SppModel::FromHeader(pm.header_message()));
      model_ = std::make_unique<model::SppModel>(std::move(m));
      added_.assign(pm.chunk_count(), 0);
    }
    uint32_t limit = std::min(chunk_limit, pm.chunk_count());
    bool changed = false;
    // Parents come before children in index order, so one pass adds every
    // chunk whose parent is present; an orphan (parent not yet here) waits.
    for (uint32_t i = 0; i < limit; ++i) {
      if (added_[i]) continue;
      auto c = pm.chunk(i);
      if (!c) continue;
      size_t before = model_->pencil_count();
      Status s = model_->AddChunk(c->info, c->raw());
      if (s.code() == Status::Code::kInvalidArgument) continue;  // orphan: retry later
      LF_RETURN_IF_ERROR(s);
      added_[i] = 1;
      changed = true;
      for (size_t p = before; p < model_->pencil_count(); ++p) {
        if (gl_) LF_RETURN_IF_ERROR(UploadPencil(p));
        int l = model_->pencil(p).id.level();
        if (static_cast<int>(pencils_at_level_.size()) <= l) pencils_at_level_.resize(l + 1, 0);
        ++pencils_at_level_[l];
      }
    }
    if (changed) cpu_renderer_.reset();
    return changed;
  }

  bool ready() const override { return model_ && model_->pencil_count() > 0 && model_->max_level() >= 0; }
  double max_depth() const override { return ready() ? model_->max_level() : 0.0; }

  // Nodes drawn when cutting the hierarchy at `level`: 20 roots, +3 per split
  // (each non-root image is one corner child; three make a split).
  double NodesAt(int level) const {
    double n = 0;
    for (int l = 0; l <= level && l < static_cast<int>(pencils_at_level_.size()); ++l) n += pencils_at_level_[l];
    return std::max(1.0, n);
  }

  double Units(double q, const Camera& camera) const override {
    if (!ready()) return 1.0;
    q = std::clamp(q, 0.0, max_depth());
    int l = static_cast<int>(std::floor(q));
    double f = q - l;
    // common/render/frame_cost.h: pencils in view = 20 * 4^level * solid angle / 4 pi,
    // capped here by the nodes actually received (a partial level).
    double omega = lf::FrustumSolidAngle(camera.fov_y_deg, static_cast<double>(camera.width) / camera.height);
    auto in_view = [&](int level) {
      return std::min(PencilsInView(level, omega), std::max(1.0, NodesAt(level) * omega / (4.0 * M_PI)));
    };
    double n = in_view(l) + f * (in_view(l + 1) - in_view(l));
    return std::max(1.0, n) * PolygonsPerPencil(kernel_) * (depth_correct_ ? 10.0 : 1.0);
  }

  Status Draw(double q, const Camera& camera, bool gl, RenderTarget* target, Image* cpu_out,
              DrawResult* result) override {
    if (!ready()) return Status::Internal("SPP view drawn before level 0 arrived");
    q = std::clamp(q, 0.0, max_depth());
    result->units = Units(q, camera);
    bool gpu = gl && kernel_ == SppKernel::kConstant && !depth_correct_;
    if (gpu) {
      CollectTriangles(q, camera, &tris_);
      result->level = 0;
      for (const auto& t : tris_) result->level = std::max(result->level, t.node.level());
      target->Bind();
      DrawTriangles(camera);
      result->path = "gpu-triangles";
      return CheckGl("SppView::Draw");
    }
    // CPU renderer: levels are whole; the fractional part rounds.
    if (!cpu_renderer_) cpu_renderer_ = std::make_unique<SppRenderer>(*model_);
    SppRenderOptions o;
    o.kernel = kernel_;
    o.depth_correct = depth_correct_;
    o.level = static_cast<int>(std::lround(q));
    o.threads = threads_;
    SppRenderStats st;
    image_ = cpu_renderer_->Render(camera, o, &st);
    result->level = st.level_drawn;
    if (gl) {
      texture_.Upload(image_, true);
      target->Bind();
      blitter_.Draw(texture_.id(), false, true, texture_.u_scale(), texture_.v_scale());
      result->path = "cpu-image";
    } else {
      *cpu_out = image_;
      result->path = "cpu";
    }
    return Status::Ok();
  }

  std::vector<std::string> kernels() const override { return {"constant", "linear-small", "linear-large"}; }
  std::string kernel() const override { return SppKernelName(kernel_); }
  Status SetKernel(const std::string& name) override {
    auto k = ParseSppKernel(name);
    if (!k) return Status::InvalidArgument("kernel '" + name + "' is not an SPP kernel (constant, linear-small, linear-large)");
    kernel_ = *k;
    return Status::Ok();
  }
  bool supports_depth_correction() const override { return model_ && model_->has_depth(); }
  void set_depth_correction(bool on) override { depth_correct_ = on && supports_depth_correction(); }
  bool depth_correction() const override { return depth_correct_; }

 private:
  Status UploadPencil(size_t p) {
    const model::SppPencil& pen = model_->pencil(p);
    if (slots_.size() <= p) slots_.resize(p + 1);
    auto& layers = slots_[p];
    layers.resize(pen.layers.size());
    int w = static_cast<int>(pen.frame.width), h = static_cast<int>(pen.frame.height);
    if (w <= 0 || h <= 0) return Status::Ok();
    if (std::max(w, h) > atlas_.page_size && atlas_.pages.empty()) atlas_.page_size = std::max(w, h);
    rgba_.resize(static_cast<size_t>(w) * h * 4);
    for (size_t li = 0; li < pen.layers.size(); ++li) {
      const model::SppLayer& L = pen.layers[li];
      Slot s;
      s.page = atlas_.Place(w, h, &s.x, &s.y);
      if (s.page < 0) return Status::ResourceExhausted("SPP pencil image " + std::to_string(w) + "x" + std::to_string(h) + " does not fit the atlas");
      s.w = w; s.h = h;
      for (size_t i = 0; i < static_cast<size_t>(w) * h; ++i) {
        bool covered = !L.stencil.empty() ? L.stencil[i] != 0 : true;
        rgba_[4 * i + 0] = L.rgb[3 * i + 0];
        rgba_[4 * i + 1] = L.rgb[3 * i + 1];
        rgba_[4 * i + 2] = L.rgb[3 * i + 2];
        rgba_[4 * i + 3] = covered ? 255 : 0;
      }
      glBindTexture(GL_TEXTURE_2D, atlas_.pages[s.page].tex);
      glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
      glTexSubImage2D(GL_TEXTURE_2D, 0, s.x, s.y, w, h, GL_RGBA, GL_UNSIGNED_BYTE, rgba_.data());
      layers[li] = s;
    }
    return CheckGl("SppView::UploadPencil");
  }

  void CollectTriangles(double q, const Camera& camera, std::vector<SppTriangle>* out) {
    int l = static_cast<int>(std::floor(q));
    double f = q - l;
    *out = CollectSppTriangles(*model_, camera, l);
    if (f <= 1e-6 || l + 1 > model_->max_level()) return;
    // Refine the share f of the level-l nodes nearest the view direction.
    glm::dvec3 toward_eye = -camera.MakeFrame().forward;
    std::vector<std::pair<double, uint64_t>> order;
    order.reserve(out->size());
    for (const auto& t : *out) {
      glm::dvec3 d = glm::normalize(t.dirs[0] + t.dirs[1] + t.dirs[2]);
      order.push_back({-glm::dot(d, toward_eye), t.node.id()});
    }
    std::sort(order.begin(), order.end());
    size_t take = static_cast<size_t>(std::lround(f * order.size()));
    std::unordered_set<uint64_t> refine;
    for (size_t i = 0; i < take; ++i) refine.insert(order[i].second);
    std::vector<SppTriangle> fine = CollectSppTriangles(*model_, camera, l + 1);
    std::vector<SppTriangle> mixed;
    mixed.reserve(out->size() + fine.size());
    for (auto& t : *out) if (!refine.count(t.node.id())) mixed.push_back(t);
    for (auto& t : fine) {
      geometry::PatchId a = t.node.level() > l ? t.node.Ancestor(l) : t.node;
      if (refine.count(a.id())) mixed.push_back(t);
    }
    *out = std::move(mixed);
  }

  void DrawTriangles(const Camera& camera) {
    glm::vec3 bg = model_->background();
    glClearColor(bg.r, bg.g, bg.b, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    // Group by atlas page.
    size_t pages = atlas_.pages.size();
    per_page_.assign(pages, {});
    for (auto& v : per_page_) v.clear();
    const double W = camera.width, H = camera.height;
    for (const auto& t : tris_) {
      if (t.pencil < 0 || static_cast<size_t>(t.pencil) >= slots_.size()) continue;
      const auto& ls = slots_[t.pencil];
      if (t.layer < 0 || static_cast<size_t>(t.layer) >= ls.size()) continue;
      const Slot& s = ls[t.layer];
      if (s.page < 0) continue;
      auto& vb = per_page_[s.page];
      for (int k = 0; k < 3; ++k) {
        double z = t.view_z[k];
        float v[10] = {static_cast<float>((2.0 * t.screen[k].x / W - 1.0) * z),
                       static_cast<float>((1.0 - 2.0 * t.screen[k].y / H) * z), 0.0f, static_cast<float>(z),
                       static_cast<float>(s.x + t.tex[k].x), static_cast<float>(s.y + t.tex[k].y),
                       static_cast<float>(s.x), static_cast<float>(s.y), static_cast<float>(s.x + s.w),
                       static_cast<float>(s.y + s.h)};
        vb.insert(vb.end(), v, v + 10);
      }
    }
    glUseProgram(program_);
    glUniform1i(loc_page_, 0);
    glUniform2f(loc_page_size_, static_cast<float>(atlas_.page_size), static_cast<float>(atlas_.page_size));
    glUniform3f(loc_bg_, bg.r, bg.g, bg.b);
    glDisable(GL_DEPTH_TEST);
    glDisable(GL_BLEND);
    glDisable(GL_CULL_FACE);
    glBindVertexArray(vao_);
    glBindBuffer(GL_ARRAY_BUFFER, vbo_);
    glActiveTexture(GL_TEXTURE0);
    for (size_t p = 0; p < pages; ++p) {
      const auto& vb = per_page_[p];
      if (vb.empty()) continue;
      glBufferData(GL_ARRAY_BUFFER, vb.size() * sizeof(float), vb.data(), GL_STREAM_DRAW);
      glBindTexture(GL_TEXTURE_2D, atlas_.pages[p].tex);
      glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(vb.size() / 10));
    }
    glBindVertexArray(0);
  }

  int threads_;
  bool gl_ = false;
  SppKernel kernel_ = SppKernel::kConstant;
  bool depth_correct_ = false;
  std::unique_ptr<model::SppModel> model_;
  std::unique_ptr<SppRenderer> cpu_renderer_;
  std::vector<uint8_t> added_;
  std::vector<double> pencils_at_level_;
  std::vector<std::vector<Slot>> slots_;  // per pencil, per layer
  Atlas atlas_;
  std::vector<uint8_t> rgba_;
  std::vector<SppTriangle> tris_;
  std::vector<std::vector<float>> per_page_;
  GLuint program_ = 0, vao_ = 0, vbo_ = 0;
  GLint loc_page_ = -1, loc_page_size_ = -1, loc_bg_ = -1;
  Image image_;
  ImageTexture texture_;
  Blitter blitter_;
};

}  // namespace

std::unique_ptr<ModelView> MakeSppView(int threads) { return std::make_unique<SppView>(threads); }

}  // namespace lf::view
