// lftool's subcommands. Each is implemented in its own file in this directory
// (lftool_<name>.cc) by the part that owns it; main.cc only dispatches.
// argv[0] of the call is the subcommand's own name ("sphere", "render", ...).
#pragma once

namespace lf::tool {

int RunSphere(int argc, char** argv);   // lftool_sphere.cc: geometry queries
int RunModel(int argc, char** argv);    // lftool_model.cc: model file inspection
int RunModelRecode2sp(int argc, char** argv);  // lftool_model_2sp.cc: `lftool model recode`
int RunRender(int argc, char** argv);   // lftool_render.cc: render a model or the ground truth
int RunCompare(int argc, char** argv);  // lftool_compare.cc: PSNR / SSIM of two images
int RunEval(int argc, char** argv);     // lftool_eval.cc: the speed/accuracy sweep
int RunEvalSession(int argc, char** argv);  // lftool_eval_session.cc: quality over time over a shaped link

}  // namespace lf::tool
