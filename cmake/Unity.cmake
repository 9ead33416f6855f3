# Unity builds (-DCMAKE_UNITY_BUILD=ON: every tree deploy/test.sh builds).
# Translation units that cannot share a unity file with their neighbours, and why.
# Everything else of a target is compiled in batches of CMAKE_UNITY_BUILD_BATCH_SIZE.
if(NOT CMAKE_UNITY_BUILD)
  return()
endif()
# Generated protobuf sources: each has file-local tables of the same names.
set_source_files_properties(${PROJECT_BINARY_DIR}/common/model/two_sphere.pb.cc
  ${PROJECT_BINARY_DIR}/common/model/spp.pb.cc
  DIRECTORY common/model PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
# lftool: each subcommand file has its own Fail(), Row, DefaultPlotScript() ...
if(TARGET lftool)
  set_target_properties(lftool PROPERTIES UNITY_BUILD OFF)
endif()
