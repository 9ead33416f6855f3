# lfserve (the daemon), lfbuild (model builder) and lftool (inspection tool).
# Subcommands live in their own files (lftool/commands.h, lfbuild/commands.h);
# main.cc only dispatches.
set(LF_COMMON_LIBS lf_util lf_geometry lf_codec lf_acquire lf_render lf_model lf_client)

# lftool eval-session's parts (bandwidth traces, shaped links, the viewer-log
# reader and quality summaries, subprocesses), a library so the tests link them.
add_library(lf_session_eval STATIC
  lftool/session/bandwidth_trace.cc lftool/session/session_quality.cc
  lftool/session/shaped_link.cc lftool/session/subprocess.cc)
target_link_libraries(lf_session_eval PUBLIC ${LF_COMMON_LIBS} nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE lf_warnings)

add_executable(lftool
  lftool/main.cc lftool/lftool_compare.cc lftool/lftool_eval.cc lftool/lftool_eval_session.cc
  lftool/lftool_model.cc lftool/lftool_model_2sp.cc lftool/lftool_model_params.cc
  lftool/lftool_model_spp.cc lftool/lftool_render.cc lftool/lftool_render_2sp.cc
  lftool/lftool_render_spp.cc lftool/lftool_sphere.cc)
target_link_libraries(lftool PRIVATE ${LF_COMMON_LIBS} lf_session_eval lf_warnings)

add_executable(lfbuild
  lfbuild/main.cc lfbuild/build_2sp.cc lfbuild/build_spp.cc lfbuild/list_scenes.cc lfbuild/shard.cc)
target_link_libraries(lfbuild PRIVATE ${LF_COMMON_LIBS} lf_warnings)

add_subdirectory(lfserve)
