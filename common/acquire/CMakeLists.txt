# lf_acquire: scenes (assimp meshes, built-in scenes), the Embree tracer, the
# ground-truth renderer, and (added by their parts) the 2SP and SPP builders.
# Every .cc here is in the library (CONFIGURE_DEPENDS); builder authors add
# their extra libraries as one target_link_libraries line each below.
file(GLOB LF_ACQUIRE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(lf_acquire STATIC ${LF_ACQUIRE_SOURCES})
target_include_directories(lf_acquire PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lf_acquire PUBLIC lf_util lf_render glm::glm PRIVATE embree assimp::assimp)
target_link_libraries(lf_acquire PUBLIC lf_model lf_codec lf_geometry)  # SPP builder (build_spp.cc)
target_link_libraries(lf_acquire PUBLIC lf_model lf_geometry)  # 2SP builder (build_2sp.cc)
