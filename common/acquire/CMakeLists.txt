# lf_acquire: scenes (assimp meshes, built-in scenes), the Embree tracer, the
# ground-truth renderer, the 2SP and SPP builders and the parts of a sharded build.
add_library(lf_acquire STATIC
  build_2sp.cc build_part.cc build_spp.cc builtin_scenes.cc ground_truth.cc scene.cc tracer.cc)
target_include_directories(lf_acquire PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lf_acquire PUBLIC lf_util lf_render lf_model lf_codec lf_geometry glm::glm
  PRIVATE lf_warnings embree assimp::assimp)
