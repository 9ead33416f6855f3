// Flags that several tools take with one meaning, registered by one function
// each: one spelling, one help text. Defaults stay each tool's own (Flags takes
// the variables' current values), so a tool's command line does not change.
//
//   lf::Flags f("lftool render", "...");
//   int width = 512, height = 512, threads = 0;
//   lf::AddImageSizeFlags(&f, &width, &height);
//   lf::AddWorkerThreadsFlag(&f, &threads);
#pragma once

#include <array>
#include <string>

#include "common/util/flags.h"

namespace lf {

// --scene: a built-in scene name or a mesh file (lfbuild --list-scenes).
// `role`: what the command does with it, e.g. "ground truth" (empty: none).
void AddSceneFlag(Flags* f, std::string* scene, const std::string& role = "");

// --width, --height: the size of the image (frame) made, in pixels.
void AddImageSizeFlags(Flags* f, int* width, int* height);

// --eye, --target (alias --look), --up, --fov: a camera in unit-sphere
// coordinates (the model or scene fits the sphere of radius 1 at the origin).
void AddCameraPoseFlags(Flags* f, std::array<double, 3>* eye, std::array<double, 3>* target,
                        std::array<double, 3>* up, double* fov_deg);

// --threads of a CPU worker pool (0 = all cores). `what` names the work, e.g.
// "the merge's coding" (empty: the command's work).
void AddWorkerThreadsFlag(Flags* f, int* threads, const std::string& what = "");

// --supersample: the ground truth's S x S rays per pixel (as lftool truth).
void AddSupersampleFlag(Flags* f, int* supersample);

// --connect HOST:PORT of lfserve and --access-token; with `tls` and `tls_ca`
// also --tls and --tls-ca.
void AddConnectFlags(Flags* f, std::string* connect, std::string* access_token, bool* tls = nullptr,
                     std::string* tls_ca = nullptr);

}  // namespace lf
