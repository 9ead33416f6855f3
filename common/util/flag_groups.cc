#include "common/util/flag_groups.h"

namespace lf {

void AddSceneFlag(Flags* f, std::string* scene, const std::string& role) {
  f->Add("--scene", scene,
         (role.empty() ? std::string() : role + ": ") + "a built-in scene name or a mesh file (lfbuild --list-scenes)");
}

void AddImageSizeFlags(Flags* f, int* width, int* height) {
  f->Add("--width", width, "image width, pixels");
  f->Add("--height", height, "image height, pixels");
}

void AddCameraPoseFlags(Flags* f, std::array<double, 3>* eye, std::array<double, 3>* target,
                        std::array<double, 3>* up, double* fov_deg) {
  f->Add("--eye", eye, "eye position X,Y,Z (unit-sphere coordinates: radius 1 at the origin)");
  f->Add("--target,--look", target, "point looked at X,Y,Z");
  f->Add("--up", up, "up vector X,Y,Z");
  f->Add("--fov", fov_deg, "vertical field of view, degrees, in (0, 180)");
}

void AddWorkerThreadsFlag(Flags* f, int* threads, const std::string& what) {
  f->Add("--threads", threads, "worker threads" + (what.empty() ? std::string() : " for " + what) + " (0 = all cores)");
}

void AddSupersampleFlag(Flags* f, int* supersample) {
  f->Add("--supersample", supersample, "ground truth: S x S rays per pixel (as lftool truth)");
}

void AddConnectFlags(Flags* f, std::string* connect, std::string* access_token, bool* tls, std::string* tls_ca) {
  f->Add("--connect", connect, "lfserve address HOST:PORT");
  f->Add("--access-token", access_token, "token the server requires, if any");
  if (tls) f->Add("--tls", tls, "connect with TLS");
  if (tls_ca) f->Add("--tls-ca", tls_ca, "PEM file of the CA to trust (TLS)");
}

}  // namespace lf
