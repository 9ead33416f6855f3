// View priority: within a level, which chunks the client's current view needs
// first. The scheduler asks for one score per pending chunk whenever the view
// changes or a level begins; higher scores are sent sooner, ties in file order.
//
// Conventions (the unit-sphere frame of the model; the View is a lf.proto.View):
//  - SPP: chunk key = the pencil's PatchId value; pencil direction d is the
//    direction from the object towards the viewers whose rays the pencil holds
//    (its image is the object seen from d), so a view ray v needs the pencil
//    whose d is nearest -v. A pencil is "in view" if some ray of the view that
//    meets the unit sphere is within the pencil's angular radius of -d.
//  - 2SP: chunk key = (first_pair << 32) | last_pair, pair = src_face * 60 +
//    dst_face over the 60 top-level patches. A pair is "in view" if a view ray
//    that meets the sphere passes through both patches (either order). A chunk
//    scores by the fraction of its pairs in view.
// The view is the camera's real frustum: a rectangular pyramid from `eye`
// around `direction`, fov_y_deg high, aspect * that wide (in tangents), turned
// by `up`; only its rays that meet the unit sphere count. A narrow view
// therefore needs fewer chunks than a wide one.
// Scores: in view 1 + closeness to the view axis in (0, 1]; not in view 0 (so
// those keep file order, after everything in view). A view that sees none of
// the unit sphere (Sees() false) is not used at all: the scheduler keeps the
// previous order.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <vector>

#include <glm/glm.hpp>

#include "common/codec/model_file.h"
#include "protocol/lfproto.pb.h"

namespace lf::serve {

class ViewPriority {
 public:
  virtual ~ViewPriority() = default;
  // scores->size() becomes indices.size(); (*scores)[i] is the score of chunk indices[i].
  virtual void Score(const proto::View& view, std::span<const uint32_t> indices, std::vector<float>* scores) const = 0;
};

// A priority for the chunks of `reader`'s model, or nullptr when the kind's
// geometry is not available (the scheduler then keeps file order).
std::unique_ptr<ViewPriority> MakeViewPriority(const codec::ModelReader& reader);

// The pieces, exposed for tests.
struct ViewFrustum {
  glm::dvec3 eye, forward, right, up;  // orthonormal (lf::Camera::MakeFrame)
  double tan_x, tan_y;                 // half-extents of the image plane at distance 1
  glm::dvec3 corners[4];               // the pyramid's edge directions, normalised, in order around it
  glm::dvec3 sides[4];                 // inward unit normals of its faces: v in view iff dot(v, sides[i]) >= 0
  bool eye_inside;                     // |eye| <= 1: every ray meets the sphere
  glm::dvec3 to_centre;                // normalised, valid when !eye_inside
  double sphere_half_angle;            // asin(1 / |eye|) when !eye_inside, else pi
  bool sees_sphere;                    // some ray of the pyramid meets the unit sphere
};
ViewFrustum MakeViewFrustum(const proto::View& view);
// Angle from unit direction u to the nearest ray direction of the pyramid (0 inside).
double AngleToPyramid(const ViewFrustum& f, const glm::dvec3& u);
// Score of a view-ray direction cone (axis `ray_dir`, normalised, angular
// radius `radius`): in view if the cone meets a ray of the pyramid and a ray
// that meets the sphere (each tested on its own, so conservative by at most
// `radius` where the frustum's edge crosses the sphere's outline).
float ScoreRayDirection(const ViewFrustum& f, const glm::dvec3& ray_dir, double radius);
// True when the view sees some of the unit sphere.
bool SeesSphere(const proto::View& view);

// SPP from precomputed pencil directions (one per chunk, normalised) and radii.
std::unique_ptr<ViewPriority> MakeSppPriority(std::vector<glm::dvec3> pencil_dirs, std::vector<double> radii);
// 2SP from the 60 top-level patch centres (normalised), their angular radius
// and every chunk's key.
std::unique_ptr<ViewPriority> MakeTwoSpherePriority(std::vector<glm::dvec3> face_centres, double face_radius,
                                                    std::vector<uint64_t> keys);

}  // namespace lf::serve
