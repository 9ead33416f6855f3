// What lfview tells the server about its camera (--policy), and how often.
//
//   view           (default, the product) Subscribe.view carries the camera
//                  the stream starts with; a ViewUpdate follows when the
//                  camera moves, at most one per kMinViewUpdateMs (moves in
//                  between are coalesced: the camera at send time goes out).
//   breadth-first  no view is ever sent: the server sends in file order.
//   whole-file     no view; frames show only the model's background until the
//                  whole stream has arrived, then the model (the "download
//                  the file, then look at it" baseline).
#pragma once

#include <string>

#include "common/geometry/camera.h"
#include "common/util/status.h"

namespace lf::view {

enum class StreamPolicy { kView, kBreadthFirst, kWholeFile };

inline StatusOr<StreamPolicy> ParseStreamPolicy(const std::string& name) {
  if (name == "view") return StreamPolicy::kView;
  if (name == "breadth-first") return StreamPolicy::kBreadthFirst;
  if (name == "whole-file") return StreamPolicy::kWholeFile;
  return Status::InvalidArgument("--policy: unknown policy '" + name + "' (view, breadth-first or whole-file)");
}

inline const char* StreamPolicyName(StreamPolicy p) {
  switch (p) {
    case StreamPolicy::kView: return "view";
    case StreamPolicy::kBreadthFirst: return "breadth-first";
    case StreamPolicy::kWholeFile: return "whole-file";
  }
  return "?";
}

inline bool SameCamera(const Camera& a, const Camera& b) {
  return a.eye == b.eye && a.target == b.target && a.up == b.up && a.fov_y_deg == b.fov_y_deg &&
         a.width == b.width && a.height == b.height;
}

// Decides when a moved camera is sent as a ViewUpdate: never the camera last
// sent again, and at most one send per min_interval_ms.
class ViewUpdateLimiter {
 public:
  static constexpr double kMinViewUpdateMs = 50;
  explicit ViewUpdateLimiter(double min_interval_ms = kMinViewUpdateMs) : interval_(min_interval_ms) {}

  // The camera the server already has (Subscribe.view), sent at now_ms.
  void MarkSent(const Camera& c, double now_ms) {
    last_ = c;
    last_ms_ = now_ms;
    has_last_ = true;
  }
  // True when `c` should be sent now (then it counts as sent). A camera that
  // differs but comes too soon stays pending: a later call sends the camera of
  // that moment once the interval has passed.
  bool ShouldSend(const Camera& c, double now_ms) {
    if (has_last_ && SameCamera(c, last_)) return false;
    if (has_last_ && now_ms - last_ms_ < interval_) return false;
    MarkSent(c, now_ms);
    return true;
  }
  bool pending(const Camera& c) const { return !has_last_ || !SameCamera(c, last_); }

 private:
  double interval_;
  Camera last_;
  double last_ms_ = 0;
  bool has_last_ = false;
};

}  // namespace lf::view
