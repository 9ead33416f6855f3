# lf_geometry: sphere generators, patch ids and implicit topology, exact
# predicates, point -> patch, ray -> sphere raster.
add_library(lf_geometry STATIC locator.cc patch_map.cc predicates.cc ray_sphere.cc sphere.cc)
target_include_directories(lf_geometry PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lf_geometry PUBLIC lf_util glm::glm PRIVATE lf_warnings)
# Bit-identical vertices from every side need the same rounding everywhere:
# no fused multiply-add contraction (matters with -march=native).
target_compile_options(lf_geometry PRIVATE -ffp-contract=off)
