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
#include <chrono>
#include <atomic>
#include <cmath>
#include <future>
#include <memory>

#include "client/lfview/decode_worker.h"
#include "client/lfview/model_view.h"
#include "client/lfview/sim_cost.h"
#include "common/model/two_sphere.h"
#include "common/render/render_2sp.h"
#include "common/util/log.h"

namespace lf::view {
namespace {

constexpr int kMinSide = 16;

class TwoSphereView final : public ModelView {
 public:
  TwoSphereView(int threads, bool sync_decode, int locator_level)
      : threads_(threads), sync_decode_(sync_decode), worker_(sync_decode) {
    if (locator_level < 0) return;
    // The renderer's locator tables take a few hundred ms to build and do
    // not depend on the data: they are built on a thread of their own from
    // the moment the view exists (before the stream connects), beside the
    // worker's decoding, and every renderer of this model shares them
    // (render_2sp.h). A decoded model waits for them, not the worker.
    locator_level_ = std::min(locator_level, geometry::kMaxLevel);
    auto build = [level = locator_level_] {
      const double t0 = NowMsSteady(), c0 = ThreadCpuMs();
      auto l = geometry::SharedLocator(geometry::Generator::k2SP, level);
      log::Debug("tsp_locator", {{"level", level}, {"ms", NowMsSteady() - t0}, {"cpu_ms", ThreadCpuMs() - c0}});
      return l;
    };
    if (sync_decode) {
      locator_ = build();
      locator_ready_.store(true, std::memory_order_release);
    } else {
      locator_future_ = std::async(std::launch::async, build);
    }
  }

  const char* kind_name() const override { return "2sp"; }
  void set_level_by_level(bool on) override { level_by_level_ = on; }
  Status InitGl() override {
    gl_ready_ = true;
    return blitter_.Init();
  }

  StatusOr<bool> Update(const client::PartialModel& pm, uint32_t chunk_limit, bool /*force: every new chunk is decoded anyway*/) override {
    // Synchronous: every level's job here, one after the other (nothing is
    // drawn between them, so level by level changes nothing but the order).
    bool changed = false;
    do {
      auto u = UpdateOnce(pm, chunk_limit);
      if (!u.ok()) return u.status();
      changed = *u || changed;
    } while (sync_decode_ && deferred_);
    return changed;
  }

  StatusOr<bool> UpdateOnce(const client::PartialModel& pm, uint32_t chunk_limit) {
    bool changed = Collect();
    LF_RETURN_IF_ERROR(job_status_);
    if (job_posted_) return changed;
    uint32_t limit = std::min(chunk_limit, pm.chunk_count());
    uint32_t held = 0;
    for (uint32_t i = 0; i < limit; ++i) held += pm.has_chunk(i) ? 1 : 0;
    if (held == posted_held_) return changed;
    // A job whenever chunks arrived and the worker is free: it decodes only
    // the chunks not decoded before (below), so the view's chunks, which the
    // server sends first within a level, are drawn as they arrive; chunks
    // arriving while a job runs go together into the next.
    int complete = 0;
    for (uint32_t l = 0; l < pm.levels(); ++l) {
      bool all = true;
      for (uint32_t i = pm.level_begin(l); i < pm.level_begin(l + 1); ++i) {
        if (i >= limit || !pm.has_chunk(i)) { all = false; break; }
      }
      if (!all) break;
      ++complete;
    }
    if (complete > seen_complete_) {
      log::Debug("tsp_level_seen", {{"levels_complete", complete}, {"held", held}});
      seen_complete_ = complete;
    }
    // The worker gets the chunks (shared, immutable payloads) and the header.
    std::vector<std::shared_ptr<const client::ReceivedChunk>> chunks;
    chunks.reserve(held);
    for (uint32_t i = 0; i < limit; ++i)
      if (auto c = pm.chunk(i)) chunks.push_back(std::move(c));
    posted_held_ = static_cast<uint32_t>(chunks.size());
    posted_complete_ = complete;
    job_posted_ = true;
    auto header = pm.header_message();
    std::vector<uint8_t> header_copy(header.begin(), header.end());
    post_ms_ = NowMsSteady();
    worker_.TryRun([this, chunks = std::move(chunks), header_copy = std::move(header_copy), complete,
                    one_level = level_by_level_] {
      const double t0 = NowMsSteady();
      // Incremental: the levels decoded at the last job, complete ones and
      // the partial one after them, are kept (base_, the worker's own) and
      // only the chunks not in them are decoded onto them
      // (ExtendTwoSphereChunks: the same nodes as a rebuild from all chunks).
      model::TwoSphereModel base = std::move(base_);
      base_ = {};
      const uint32_t from = static_cast<uint32_t>(base.levels_held());
      std::vector<model::RawChunk> raw;
      raw.reserve(chunks.size());
      for (const auto& c : chunks) {
        if (c->info.level + 1 < from) continue;
        if (c->info.level + 1 == from && base.levels[c->info.level].pair_held[c->info.key >> 32] != 0) continue;
        auto bytes = c->raw();
        raw.push_back({c->info, std::vector<uint8_t>(bytes.begin(), bytes.end())});
      }
      // Level by level: the chunks of deeper levels wait for the next job,
      // so this level is drawn first.
      size_t deferred = 0;
      if (one_level && !raw.empty()) {
        uint32_t lowest = raw.front().info.level;
        for (const auto& c : raw) lowest = std::min(lowest, c.info.level);
        const size_t before = raw.size();
        std::erase_if(raw, [lowest](const model::RawChunk& c) { return c.info.level > lowest; });
        deferred = before - raw.size();
      }
      const size_t decoded_chunks = raw.size();
      const double t1 = NowMsSteady();
      const double c1 = ThreadCpuMs();
      int pending = 0;
      auto m = from > 0 ? model::ExtendTwoSphereChunks(header_copy, std::move(base), std::move(raw), &pending)
                        : model::DecodeTwoSphereChunks(header_copy, std::move(raw), &pending);
      const double t2 = NowMsSteady();
      const double decode_cpu_ms = ThreadCpuMs() - c1;
      if (!m.ok()) {
        job_status_ = m.status();
        return;
      }
      auto d = std::make_unique<Decoded>();
      d->model = std::make_unique<model::TwoSphereModel>(std::move(m).value());
      // Deferred chunks go into the next job, unless nothing here could be
      // decoded (chunks whose level above has not arrived: they wait for it).
      d->more = deferred > 0 && static_cast<size_t>(pending) < decoded_chunks;
      // The next job's base: a copy of the complete levels and the partial
      // one after them, unless every level is complete (nothing more can
      // come: the drawn model is the worker's, not copied).
      if (model::CompleteLevelCount(*d->model) <= d->model->max_level()) base_ = model::ExtendableLevels(*d->model);
      const double t3 = NowMsSteady();
      // With the shared locator still building, the renderer is made by the
      // render thread once it is there (Collect), so the worker can go on
      // decoding what arrives meanwhile.
      if (!WaitsForLocator(*d->model) || locator_ready_.load(std::memory_order_acquire))
        d->renderer = std::make_unique<TwoSphereRenderer>(*d->model);
      const double t4 = NowMsSteady();
      log::Debug("tsp_decode", {{"chunks", chunks.size()}, {"decoded_chunks", decoded_chunks},
                                {"from_level", from}, {"levels_complete", complete}, {"deferred_chunks", deferred},
                                {"wait_ms", t0 - post_ms_}, {"copy_ms", t1 - t0}, {"decode_ms", t2 - t1},
                                {"decode_cpu_ms", decode_cpu_ms}, {"base_ms", t3 - t2}, {"renderer_ms", t4 - t3},
                                {"renderer_deferred", d->renderer == nullptr}});
      job_result_ = std::move(d);
    });
    changed = Collect() || changed;  // synchronous: done already
    LF_RETURN_IF_ERROR(job_status_);
    return changed;
  }

  // A job running, chunks left for the next job, or a decoded model waiting
  // for the locator.
  bool decoding() const override { return job_posted_ || deferred_ || pending_ != nullptr; }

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
    o.threads = RenderThreads(threads_, decoding());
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
  bool sync_decode_;
  bool gl_ready_ = false;
  TwoSphereKernel kernel_ = TwoSphereKernel::kConstant;
  // A decoded model and its renderer (which refers to it).
  struct Decoded {
    std::unique_ptr<model::TwoSphereModel> model;
    std::unique_ptr<TwoSphereRenderer> renderer;
    bool more = false;  // chunks handed over were left for the next job
    ~Decoded() { renderer.reset(); }
  };
  // The renderer of `m` would share the locator being built here (and so
  // must wait for it rather than build its own).
  bool WaitsForLocator(const model::TwoSphereModel& m) const {
    if (locator_level_ < 0) return false;
    int deepest = std::clamp(std::max(m.max_level(), m.levels_held() - 1), 0, geometry::kMaxLevel);
    return deepest == locator_level_;
  }
  // Render thread: the shared locator's tables are built (never blocks).
  bool LocatorReady() {
    if (locator_) return true;
    if (!locator_future_.valid()) return locator_level_ < 0;
    if (locator_future_.wait_for(std::chrono::seconds(0)) != std::future_status::ready) return false;
    locator_ = locator_future_.get();
    locator_ready_.store(true, std::memory_order_release);
    return true;
  }
  // Render thread: takes a finished job's model (held in pending_ until the
  // locator is built, a newer job's replacing it); true when the drawn
  // model changed.
  bool Collect() {
    if (job_posted_ && worker_.idle()) {
      job_posted_ = false;
      if (job_result_) {
        deferred_ = job_result_->more;
        if (deferred_) posted_held_ = 0;  // the next Update posts the rest
      }
      if (job_result_) pending_ = std::move(job_result_);
      job_result_.reset();
    }
    if (!pending_) return false;
    if (!pending_->renderer) {
      if (!LocatorReady()) return false;
      pending_->renderer = std::make_unique<TwoSphereRenderer>(*pending_->model);  // shared locator: ~0.03 ms
    }
    renderer_.reset();
    model_ = std::move(pending_->model);
    renderer_ = std::move(pending_->renderer);
    pending_.reset();
    log::Debug("tsp_swap", {{"since_post_ms", NowMsSteady() - post_ms_}, {"levels_held", model_->levels_held()}});
    return true;
  }

  std::unique_ptr<model::TwoSphereModel> model_;
  std::unique_ptr<TwoSphereRenderer> renderer_;
  uint32_t posted_held_ = 0;    // chunks of the last job posted
  int posted_complete_ = -1;    // complete levels then
  bool job_posted_ = false;
  bool level_by_level_ = false;
  bool deferred_ = false;  // the last job left chunks handed over for the next
  double post_ms_ = 0;
  int seen_complete_ = 0;
  static double NowMsSteady() {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now().time_since_epoch()).count();
  }
  Image image_;
  ImageTexture texture_;
  Blitter blitter_;
  // Written by the worker's job, read after it finished (decode_worker.h).
  std::unique_ptr<Decoded> job_result_;
  Status job_status_;
  std::unique_ptr<Decoded> pending_;  // render thread's: decoded, waiting for the locator
  model::TwoSphereModel base_;  // the worker's: complete levels decoded so far
  // The shared locator of locator_level_ (< 0: none; each renderer gets
  // its own from SharedLocator): built by locator_future_'s thread, then
  // held by the render thread (locator_) for the renderers to share.
  int locator_level_ = -1;
  std::shared_ptr<const geometry::Locator> locator_;
  std::atomic<bool> locator_ready_{false};  // locator_ set: jobs may make renderers
  std::future<std::shared_ptr<const geometry::Locator>> locator_future_;  // joins on destruction
  DecodeWorker worker_;  // last: stopped before the members above go
};

}  // namespace

std::unique_ptr<ModelView> MakeTwoSphereView(int threads, bool sync_decode, int locator_level) {
  return std::make_unique<TwoSphereView>(threads, sync_decode, locator_level);
}

}  // namespace lf::view
