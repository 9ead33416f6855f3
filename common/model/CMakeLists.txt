# lf_model: the 2SP trees (two_sphere*) and the SPP pencil hierarchy (spp*),
# full and partial (progressive) models. Generated headers land under
# ${PROJECT_BINARY_DIR}/common/model, so sources include "common/model/xxx.pb.h".
add_library(lf_model STATIC spp_model.cc two_sphere.cc two_sphere_rans.cc)
protobuf_generate(TARGET lf_model
  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/spp.proto ${CMAKE_CURRENT_SOURCE_DIR}/two_sphere.proto
  IMPORT_DIRS ${PROJECT_SOURCE_DIR}
  PROTOC_OUT_DIR ${PROJECT_BINARY_DIR}/common/model)
target_include_directories(lf_model PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
target_link_libraries(lf_model PUBLIC lf_geometry lf_codec lf_util protobuf::libprotobuf glm::glm
  PRIVATE lf_warnings zstd::libzstd_shared)
