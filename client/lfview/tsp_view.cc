// 2SP in the viewer: the CPU renderer (common/render/render_2sp.h, all cores)
// draws at a resolution tied to the chosen depth; with GL the image is uploaded
// as a texture and drawn over the render target (linear filtering when scaled).
//
// Detail knob: depth q in [0, L], L = deepest level held. The image is drawn
// at scale 2^(q - L) of the output (pixels x 4 per level, like the patch
// count) using the levels 0 .. floor(q); the renderer's pre-filter then looks
// up the level whose patches match the pixel footprint. Cost model ("pixels and
// level"): units = sphere pixels at that scale x samples per pixel of the
// kernel (1 constant, 9 linear) x (1 + q) (the lookup level follows q smoothly).
#include <algorithm>
#include <cmath>
#include <memory>

#include "client/lfview/model_view.h"
#include "common/model/two_sphere.h"
#include "common/render/render_2sp.h"

namespace lf::view {
namespace {

constexpr int kMinSide = 16;

class TwoSphereView final : public ModelView {
 public:
  explicit TwoSphereView(int threads) : threads_(threads) {}

  const char* kind_name() const override { return "2sp"; }
  Status InitGl() override {
    gl_ready_ = true;
    return blitter_.Init();
  }

  StatusOr<bool> Update(const client::PartialModel& pm, uint32_t chunk_limit, bool force) override {
    uint32_t limit = std::min(chunk_limit, pm.chunk_count());
    uint32_t held = 0;
    for (uint32_t i = 0; i < limit; ++i) held += pm.has_chunk(i) ? 1 : 0;
    if (held == used_) return false;
    // Decoding rebuilds the whole model from all chunks held; do it when a
    // level completes (or when asked), not for every chunk.
    int complete = 0;
    for (uint32_t l = 0; l < pm.levels(); ++l) {
      bool all = true;
      for (uint32_t i = pm.level_begin(l); i < pm.level_begin(l + 1); ++i) {
        if (i >= limit || !pm.has_chunk(i)) { all = false; break; }
      }
      if (!all) break;
      ++complete;
    }
    if (!force && complete == complete_ && model_) return false;
    std::vector<model::RawChunk> raw;
    raw.reserve(held);
    for (uint32_t i = 0; i < limit; ++i) {
      auto c = pm.chunk(i);
      if (!c) continue;
      auto bytes = c->raw();
      raw.push_back({c->info, std::vector<uint8_t>(bytes.begin(), bytes.end())});
    }
    LF_ASSIGN_OR_RETURN(model::TwoSphereModel m,
                        model::DecodeTwoSphereChunks(pm.header_message(), std::move(raw)));
    auto next = std::make_unique<model::TwoSphereModel>(std::move(m));
    renderer_.reset();
    model_ = std::move(next);
    renderer_ = std::make_unique<TwoSphereRenderer>(*model_);
    used_ = held;
    complete_ = complete;
    return true;
  }

  bool ready() const override { return model_ && model_->levels_held() > 0; }
  double max_depth() const override { return ready() ? model_->levels_held() - 1 : 0.0; }

  double Scale(double q) const { return std::pow(2.0, q - max_depth()); }
  void ScaledSize(const Camera& c, double q, int* w, int* h) const {
    double s = Scale(q);
    *w = std::max(kMinSide, static_cast<int>(std::lround(c.width * s)));
    *h = std::max(kMinSide, static_cast<int>(std::lround(c.height * s)));
    *w = std::min(*w, c.width);
    *h = std::min(*h, c.height);
  }
  int LevelsFor(double q) const { return std::clamp(static_cast<int>(std::floor(q + 1e-9)) + 1, 1, model_->levels_held()); }

  double Units(double q, const Camera& camera) const override {
    if (!ready()) return 1.0;
    int w, h;
    ScaledSize(camera, q, &w, &h);
    double samples = kernel_ == TwoSphereKernel::kLinear ? 9.0 : 1.0;
    return std::max(1.0, SpherePixels(camera, w, h)) * samples * (1.0 + q);
  }

  Status Draw(double q, const Camera& camera, bool gl, RenderTarget* target, Image* cpu_out,
              DrawResult* result) override {
    if (!ready()) return Status::Internal("2SP view drawn before level 0 arrived");
    q = std::clamp(q, 0.0, max_depth());
    Camera small = camera;
    ScaledSize(camera, q, &small.width, &small.height);
    TwoSphereRenderOptions o;
    o.kernel = kernel_;
    o.levels = LevelsFor(q);
    o.threads = threads_;
    TwoSphereRenderStats st;
    renderer_->Render(small, o, &image_, &st);
    bool full = small.width == camera.width && small.height == camera.height;
    if (gl) {
      texture_.Upload(image_, full);
      target->Bind();
      blitter_.Draw(texture_.id(), false, true, texture_.u_scale(), texture_.v_scale());
      result->path = full ? "cpu-image" : "cpu-image-scaled";
    } else {
      *cpu_out = full ? image_ : ResizeBilinear(image_, camera.width, camera.height);
      result->path = "cpu";
    }
    result->units = Units(q, camera);
    result->level = std::max(0, st.deepest_level);
    return Status::Ok();
  }

  std::vector<std::string> kernels() const override { return {"constant", "linear"}; }
  std::string kernel() const override { return TwoSphereKernelName(kernel_); }
  Status SetKernel(const std::string& name) override {
    if (name == "constant") kernel_ = TwoSphereKernel::kConstant;
    else if (name == "linear") kernel_ = TwoSphereKernel::kLinear;
    else return Status::InvalidArgument("kernel '" + name + "' is not a 2SP kernel (constant, linear)");
    return Status::Ok();
  }

 private:
  int threads_;
  bool gl_ready_ = false;
  TwoSphereKernel kernel_ = TwoSphereKernel::kConstant;
  std::unique_ptr<model::TwoSphereModel> model_;
  std::unique_ptr<TwoSphereRenderer> renderer_;
  uint32_t used_ = 0;
  int complete_ = -1;
  Image image_;
  ImageTexture texture_;
  Blitter blitter_;
};

}  // namespace

std::unique_ptr<ModelView> MakeTwoSphereView(int threads) { return std::make_unique<TwoSphereView>(threads); }

}  // namespace lf::view
