#include "common/acquire/tracer.h"

#include <cmath>
#include <cstring>

#include <embree3/rtcore.h>

#include "common/util/log.h"

namespace lf {

struct Tracer::Impl {
  RTCDevice device = nullptr;
  RTCScene scene = nullptr;
  unsigned tri_geom = RTC_INVALID_GEOMETRY_ID;
  unsigned sphere_geom = RTC_INVALID_GEOMETRY_ID;
  const std::vector<SphereObject>* spheres = nullptr;
  ~Impl() {
    if (scene) rtcReleaseScene(scene);
    if (device) rtcReleaseDevice(device);
  }
};

namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

void EmbreeError(void*, RTCError code, const char* str) {
  log::Error("embree_error", {{"code", static_cast<int>(code)}, {"message", str ? str : ""}});
}

// ---- Analytic spheres as Embree user geometry --------------------------------

void SphereBounds(const RTCBoundsFunctionArguments* args) {
  const auto* spheres = static_cast<const std::vector<SphereObject>*>(args->geometryUserPtr);
  const SphereObject& s = (*spheres)[args->primID];
  RTCBounds* b = args->bounds_o;
  // Padded by a relative epsilon so float rounding never clips the sphere.
  double r = s.radius * (1 + 1e-6) + 1e-7;
  b->lower_x = static_cast<float>(s.center.x - r);
  b->lower_y = static_cast<float>(s.center.y - r);
  b->lower_z = static_cast<float>(s.center.z - r);
  b->upper_x = static_cast<float>(s.center.x + r);
  b->upper_y = static_cast<float>(s.center.y + r);
  b->upper_z = static_cast<float>(s.center.z + r);
}

// Nearest root of |o + t d - c| = r in [tnear, tfar]; false if none.
inline bool SphereHit(const SphereObject& s, const glm::dvec3& o, const glm::dvec3& d, double tnear, double tfar,
                      double* t) {
  glm::dvec3 oc = o - s.center;
  double a = glm::dot(d, d);
  double b = glm::dot(oc, d);
  double c = glm::dot(oc, oc) - s.radius * s.radius;
  double disc = b * b - a * c;
  if (!(disc >= 0) || !(a > 0)) return false;
  double sq = std::sqrt(disc);
  // Numerically stable roots.
  double q = b >= 0 ? -(b + sq) : -(b - sq);
  double t0 = q / a, t1 = q != 0 ? c / q : t0;
  if (t0 > t1) std::swap(t0, t1);
  if (t0 >= tnear && t0 <= tfar) { *t = t0; return true; }
  if (t1 >= tnear && t1 <= tfar) { *t = t1; return true; }
  return false;
}

void SphereIntersect(const RTCIntersectFunctionNArguments* args) {
  const auto* spheres = static_cast<const std::vector<SphereObject>*>(args->geometryUserPtr);
  const SphereObject& s = (*spheres)[args->primID];
  RTCRayN* rays = RTCRayHitN_RayN(args->rayhit, args->N);
  RTCHitN* hits = RTCRayHitN_HitN(args->rayhit, args->N);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    glm::dvec3 o(RTCRayN_org_x(rays, args->N, i), RTCRayN_org_y(rays, args->N, i), RTCRayN_org_z(rays, args->N, i));
    glm::dvec3 d(RTCRayN_dir_x(rays, args->N, i), RTCRayN_dir_y(rays, args->N, i), RTCRayN_dir_z(rays, args->N, i));
    double t;
    if (!SphereHit(s, o, d, RTCRayN_tnear(rays, args->N, i), RTCRayN_tfar(rays, args->N, i), &t)) continue;
    RTCRayN_tfar(rays, args->N, i) = static_cast<float>(t);
    glm::dvec3 ng = o + t * d - s.center;
    RTCHitN_Ng_x(hits, args->N, i) = static_cast<float>(ng.x);
    RTCHitN_Ng_y(hits, args->N, i) = static_cast<float>(ng.y);
    RTCHitN_Ng_z(hits, args->N, i) = static_cast<float>(ng.z);
    RTCHitN_u(hits, args->N, i) = 0.0f;
    RTCHitN_v(hits, args->N, i) = 0.0f;
    RTCHitN_primID(hits, args->N, i) = args->primID;
    RTCHitN_geomID(hits, args->N, i) = args->geomID;
    RTCHitN_instID(hits, args->N, i, 0) = args->context->instID[0];
  }
}

void SphereOccluded(const RTCOccludedFunctionNArguments* args) {
  const auto* spheres = static_cast<const std::vector<SphereObject>*>(args->geometryUserPtr);
  const SphereObject& s = (*spheres)[args->primID];
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] != -1) continue;
    glm::dvec3 o(RTCRayN_org_x(args->ray, args->N, i), RTCRayN_org_y(args->ray, args->N, i),
                 RTCRayN_org_z(args->ray, args->N, i));
    glm::dvec3 d(RTCRayN_dir_x(args->ray, args->N, i), RTCRayN_dir_y(args->ray, args->N, i),
                 RTCRayN_dir_z(args->ray, args->N, i));
    double t;
    if (SphereHit(s, o, d, RTCRayN_tnear(args->ray, args->N, i), RTCRayN_tfar(args->ray, args->N, i), &t))
      RTCRayN_tfar(args->ray, args->N, i) = -kInf;
  }
}

// Fills an Embree ray from ours; false if the ray is unusable (zero/NaN).
inline bool ToEmbree(const Ray& r, RTCRay* e) {
  double len = glm::length(r.direction);
  if (!(len > 0) || !std::isfinite(len) || !std::isfinite(r.origin.x) || !std::isfinite(r.origin.y) ||
      !std::isfinite(r.origin.z) || std::isnan(r.tnear) || std::isnan(r.tfar))
    return false;
  glm::dvec3 d = r.direction / len;
  e->org_x = static_cast<float>(r.origin.x);
  e->org_y = static_cast<float>(r.origin.y);
  e->org_z = static_cast<float>(r.origin.z);
  e->dir_x = static_cast<float>(d.x);
  e->dir_y = static_cast<float>(d.y);
  e->dir_z = static_cast<float>(d.z);
  e->tnear = static_cast<float>(std::max(0.0, r.tnear));
  e->tfar = r.tfar >= 3.0e38 ? kInf : static_cast<float>(r.tfar);
  e->time = 0.0f;
  e->mask = 0xffffffffu;
  e->id = 0;
  e->flags = 0;
  return e->tnear <= e->tfar;
}

}  // namespace

StatusOr<std::unique_ptr<Tracer>> Tracer::Create(Scene scene, TracerOptions options) {
  if (scene.triangles.empty() && scene.spheres.empty())
    return Status::InvalidArgument(scene.name + ": cannot trace an empty scene");
  if (scene.triangle_material.size() != scene.triangles.size())
    return Status::InvalidArgument(scene.name + ": triangle_material size differs from the triangle count");
  for (const auto& t : scene.triangles)
    if (t.x >= scene.positions.size() || t.y >= scene.positions.size() || t.z >= scene.positions.size())
      return Status::InvalidArgument(scene.name + ": a triangle indexes a vertex out of range");
  if (scene.materials.empty()) scene.materials.push_back(Material{});
  for (auto& m : scene.triangle_material) m = std::min<uint32_t>(m, static_cast<uint32_t>(scene.materials.size() - 1));
  for (auto& s : scene.spheres) s.material = std::min<uint32_t>(s.material, static_cast<uint32_t>(scene.materials.size() - 1));
  for (auto& m : scene.materials)
    if (m.texture >= static_cast<int>(scene.textures.size())) m.texture = -1;

  std::unique_ptr<Tracer> t(new Tracer());
  t->scene_ = std::move(scene);
  t->options_ = options;
  t->background_ = options.override_background ? options.background : t->scene_.background;
  t->impl_ = std::make_unique<Impl>();
  Impl& im = *t->impl_;
  im.device = rtcNewDevice(nullptr);
  if (!im.device) return Status::Internal("embree: cannot create a device (error " + std::to_string(rtcGetDeviceError(nullptr)) + ")");
  rtcSetDeviceErrorFunction(im.device, EmbreeError, nullptr);
  im.scene = rtcNewScene(im.device);
  rtcSetSceneBuildQuality(im.scene, RTC_BUILD_QUALITY_HIGH);
  rtcSetSceneFlags(im.scene, RTC_SCENE_FLAG_ROBUST);
  const Scene& s = t->scene_;
  if (!s.triangles.empty()) {
    RTCGeometry g = rtcNewGeometry(im.device, RTC_GEOMETRY_TYPE_TRIANGLE);
    auto* v = static_cast<float*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), s.positions.size()));
    auto* idx = static_cast<unsigned*>(
        rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), s.triangles.size()));
    if (!v || !idx) {
      rtcReleaseGeometry(g);
      return Status::ResourceExhausted(s.name + ": embree could not allocate geometry buffers");
    }
    for (size_t i = 0; i < s.positions.size(); ++i) {
      v[3 * i] = static_cast<float>(s.positions[i].x);
      v[3 * i + 1] = static_cast<float>(s.positions[i].y);
      v[3 * i + 2] = static_cast<float>(s.positions[i].z);
    }
    std::memcpy(idx, s.triangles.data(), s.triangles.size() * sizeof(glm::uvec3));
    rtcCommitGeometry(g);
    im.tri_geom = rtcAttachGeometry(im.scene, g);
    rtcReleaseGeometry(g);
  }
  if (!s.spheres.empty()) {
    im.spheres = &t->scene_.spheres;
    RTCGeometry g = rtcNewGeometry(im.device, RTC_GEOMETRY_TYPE_USER);
    rtcSetGeometryUserPrimitiveCount(g, static_cast<unsigned>(s.spheres.size()));
    rtcSetGeometryUserData(g, const_cast<std::vector<SphereObject>*>(&t->scene_.spheres));
    rtcSetGeometryBoundsFunction(g, SphereBounds, nullptr);
    rtcSetGeometryIntersectFunction(g, SphereIntersect);
    rtcSetGeometryOccludedFunction(g, SphereOccluded);
    rtcCommitGeometry(g);
    im.sphere_geom = rtcAttachGeometry(im.scene, g);
    rtcReleaseGeometry(g);
  }
  rtcCommitScene(im.scene);
  RTCError err = rtcGetDeviceError(im.device);
  if (err != RTC_ERROR_NONE) return Status::Internal(s.name + ": embree scene build failed (error " + std::to_string(err) + ")");
  return t;
}

Tracer::~Tracer() = default;

TracerStats Tracer::stats() const { return {scene_.triangles.size(), scene_.spheres.size()}; }

Radiance Tracer::Shade(const Ray& ray, int depth, float* hit_t) const {
  RTCRayHit rh;
  if (!ToEmbree(ray, &rh.ray)) {
    if (hit_t) *hit_t = kInf;
    return background_;
  }
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) {
    if (hit_t) *hit_t = kInf;
    return background_;
  }
  const float t = rh.ray.tfar;
  if (hit_t) *hit_t = t;

  const glm::dvec3 d(rh.ray.dir_x, rh.ray.dir_y, rh.ray.dir_z);
  const glm::dvec3 o(rh.ray.org_x, rh.ray.org_y, rh.ray.org_z);
  glm::dvec3 p = o + static_cast<double>(t) * d;
  glm::dvec3 ng = glm::normalize(glm::dvec3(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z));
  glm::dvec3 n = ng;
  glm::vec3 base(1.0f);
  const Material* mat;
  if (rh.hit.geomID == impl_->sphere_geom) {
    const SphereObject& sp = scene_.spheres[rh.hit.primID];
    mat = &scene_.materials[sp.material];
    p = sp.center + sp.radius * ng;  // exactly on the surface
  } else {
    const glm::uvec3 tri = scene_.triangles[rh.hit.primID];
    mat = &scene_.materials[scene_.triangle_material[rh.hit.primID]];
    const float u = rh.hit.u, v = rh.hit.v, w = 1.0f - u - v;
    if (!scene_.normals.empty()) {
      glm::vec3 sn = w * scene_.normals[tri.x] + u * scene_.normals[tri.y] + v * scene_.normals[tri.z];
      float len = glm::length(sn);
      if (len > 1e-12f) n = glm::dvec3(sn / len);
    }
    if (!scene_.colors.empty())
      base *= w * scene_.colors[tri.x] + u * scene_.colors[tri.y] + v * scene_.colors[tri.z];
    if (mat->texture >= 0 && !scene_.uvs.empty()) {
      glm::vec2 uv = w * scene_.uvs[tri.x] + u * scene_.uvs[tri.y] + v * scene_.uvs[tri.z];
      base *= scene_.textures[mat->texture].Sample(uv.x, uv.y);
    }
  }
  // Two-sided: both normals face the incoming ray.
  if (glm::dot(ng, d) > 0) ng = -ng;
  if (glm::dot(n, ng) < 0) n = -n;
  if (mat->checker_scale > 0) {
    long long cx = static_cast<long long>(std::floor(p.x * mat->checker_scale));
    long long cz = static_cast<long long>(std::floor(p.z * mat->checker_scale));
    base *= ((cx + cz) & 1) ? mat->diffuse2 : mat->diffuse;
  } else {
    base *= mat->diffuse;
  }
  // Offset shadow/reflection origins off the surface along the geometric normal.
  const glm::dvec3 p_off = p + 2e-5 * ng;
  Radiance colour = scene_.ambient * base;
  const glm::dvec3 view = -d;
  for (const Light& light : scene_.lights) {
    glm::dvec3 l;
    double dist;
    if (light.kind == Light::Kind::kDirectional) {
      l = light.vector;
      dist = std::numeric_limits<double>::infinity();
    } else {
      l = light.vector - p;
      dist = glm::length(l);
      if (!(dist > 0)) continue;
      l /= dist;
    }
    double ndotl = glm::dot(n, l);
    if (ndotl <= 0 || glm::dot(ng, l) <= 0) continue;
    if (options_.shadows && light.casts_shadows) {
      Ray sr{p_off, l, 0.0, dist};
      if (Occluded(sr)) continue;
    }
    Radiance c = base * static_cast<float>(ndotl);
    if (mat->specular != glm::vec3(0.0f)) {
      double ndoth = glm::dot(n, glm::normalize(l + view));
      if (ndoth > 0) c += mat->specular * static_cast<float>(std::pow(ndoth, static_cast<double>(mat->shininess)));
    }
    colour += light.color * c;
  }
  if (mat->reflectivity > 0 && depth < options_.max_bounces) {
    glm::dvec3 r = d - 2.0 * glm::dot(d, n) * n;
    if (glm::dot(r, ng) <= 0) r = d - 2.0 * glm::dot(d, ng) * ng;  // keep it leaving the surface
    Ray rr{p_off, r, 0.0, std::numeric_limits<double>::infinity()};
    Radiance seen = Shade(rr, depth + 1, nullptr);
    colour = (1.0f - mat->reflectivity) * colour + mat->reflectivity * seen;
  }
  return colour;
}

Radiance Tracer::Trace(const Ray& ray, float* hit_t) const { return Shade(ray, 0, hit_t); }

void Tracer::TraceRays(const Ray* rays, int n, Radiance* out, float* hit_t) const {
  for (int i = 0; i < n; ++i) out[i] = Shade(rays[i], 0, hit_t ? hit_t + i : nullptr);
}

double Tracer::HitDistance(const Ray& ray) const {
  RTCRayHit rh;
  if (!ToEmbree(ray, &rh.ray)) return std::numeric_limits<double>::infinity();
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcIntersect1(impl_->scene, &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::numeric_limits<double>::infinity();
  return rh.ray.tfar;
}

void Tracer::HitDistances(const Ray* rays, int n, float* hit_t) const {
  for (int i = 0; i < n; ++i) hit_t[i] = static_cast<float>(HitDistance(rays[i]));
}

bool Tracer::Occluded(const Ray& ray) const {
  RTCRay r;
  if (!ToEmbree(ray, &r)) return false;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  rtcOccluded1(impl_->scene, &ctx, &r);
  return r.tfar == -kInf;
}

}  // namespace lf
