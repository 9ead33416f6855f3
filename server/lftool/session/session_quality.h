// Per-frame quality of a streaming session: the headless viewer's JSON log
// (one line per frame shown, with its camera), the ground truth at each
// logged camera (rendered once per distinct camera), and the summaries
// eval-session reports (means, time to a sustained SSIM, recoveries).
#pragma once

#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/acquire/tracer.h"
#include "common/geometry/camera.h"
#include "common/render/image.h"
#include "common/util/status.h"

namespace lf::tool {

// One line of lfview's --json-log (client/lfview/frame_log.h) as eval-session
// needs it. Required keys: frame, t_ms, levels_complete, bytes_received, eye,
// target, up (arrays of 3 finite numbers), fov_deg (0, 180), width, height
// (1..16384). Optional: image (PNG name relative to the viewer's --out),
// policy, complete.
struct LoggedFrame {
  long long frame = 0;
  double t_ms = 0;
  int levels_complete = 0;
  unsigned long long bytes_received = 0;
  Camera camera;
  std::string image;
  std::string policy;
  bool complete = false;
};

// Parses a whole log; errors name `name` and the line ("log.jsonl:12: ...").
// Blank lines are skipped; a final line without a newline that does not parse
// (a viewer killed mid-write) is dropped, any other bad line is an error.
StatusOr<std::vector<LoggedFrame>> ParseFrameLog(const std::string& text, const std::string& name);
StatusOr<std::vector<LoggedFrame>> LoadFrameLog(const std::string& path);

// A sample of quality over time.
struct QualitySample {
  double t_ms = 0;
  double ssim = 0;
};

// The first time from which every sample (in time order) is >= threshold to
// the end of the session; nullopt if the last sample is below it or there are
// no samples.
std::optional<double> TimeToSustained(const std::vector<QualitySample>& samples, double threshold);

// Dips below `threshold` after the quality first reached it: each dip lasts
// from its first sample below to the first sample back at or above.
struct Recovery {
  int dips = 0;
  double max_ms = 0;        // longest recovered dip
  bool unrecovered = false;  // the session ended inside a dip
};
Recovery Recoveries(const std::vector<QualitySample>& samples, double threshold);

// Mean SSIM weighted by how long each sample stayed on screen: sample i holds
// from its t_ms to the next sample's, the last one to end_ms. Time before the
// first sample (nothing shown) is not counted. NaN without samples or time.
double TimeWeightedMean(const std::vector<QualitySample>& samples, double end_ms);

// The indices of `n` frames to compare: every `stride`-th, thinned further so
// at most `max_count` are compared (evenly spread), the last frame always in.
// max_count <= 0: no limit.
std::vector<size_t> ChooseCompared(size_t n, int stride, int max_count);

// Ground truth at arbitrary cameras, each distinct camera (eye, target, up,
// fov, size: exact values) rendered once while it stays in the cache (the
// oldest images are dropped beyond `max_bytes`).
class GroundTruthCache {
 public:
  // scene: a built-in name or a mesh path (common/acquire/scene.h).
  static StatusOr<std::unique_ptr<GroundTruthCache>> Create(const std::string& scene, int threads, int supersample,
                                                            size_t max_bytes = size_t{512} << 20);
  const Image& Get(const Camera& camera);
  int renders() const { return renders_; }
  int lookups() const { return lookups_; }

 private:
  GroundTruthCache() = default;
  std::unique_ptr<Tracer> tracer_;
  int threads_ = 0, supersample_ = 2;
  size_t max_bytes_ = 0, bytes_ = 0;
  std::map<std::string, Image> cache_;
  std::vector<std::string> order_;  // insertion order, for eviction
  int renders_ = 0, lookups_ = 0;
};

// The cache key of a camera (exact: %a of every value).
std::string CameraKey(const Camera& c);

}  // namespace lf::tool
