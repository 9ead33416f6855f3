# lf_model: the 2SP trees (two_sphere*) and the SPP pencil hierarchy (spp*),
# full and partial (progressive) models. Every .cc and every .proto in this
# directory is part of the library (CONFIGURE_DEPENDS: adding a file needs no
# edit here). Generated headers land under ${PROJECT_BINARY_DIR}/common/model,
# so sources include "common/model/xxx.pb.h".
file(GLOB LF_MODEL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
file(GLOB LF_MODEL_PROTOS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.proto)
add_library(lf_model STATIC ${LF_MODEL_SOURCES})
if(LF_MODEL_PROTOS)
  protobuf_generate(TARGET lf_model
    PROTOS ${LF_MODEL_PROTOS}
    IMPORT_DIRS ${PROJECT_SOURCE_DIR}
    PROTOC_OUT_DIR ${PROJECT_BINARY_DIR}/common/model)
endif()
target_include_directories(lf_model PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
target_link_libraries(lf_model PUBLIC lf_geometry lf_codec lf_util protobuf::libprotobuf glm::glm
  PRIVATE zstd::libzstd_shared)
