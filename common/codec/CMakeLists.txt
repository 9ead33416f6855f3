# protobuf_generate passes the .proto's own directory as the first -I, so protoc
# writes model_header.pb.h straight into PROTOC_OUT_DIR: point that at
# <build>/common/codec so the include is "common/codec/model_header.pb.h".
add_library(lf_codec STATIC model_file.cc vq.cc image_codec.cc lossy_image.cc)
pkg_check_modules(WEBP REQUIRED IMPORTED_TARGET libwebp)
pkg_check_modules(AOM REQUIRED IMPORTED_TARGET aom)
protobuf_generate(TARGET lf_codec
  PROTOS ${CMAKE_CURRENT_SOURCE_DIR}/model_header.proto
  IMPORT_DIRS ${PROJECT_SOURCE_DIR}
  PROTOC_OUT_DIR ${PROJECT_BINARY_DIR}/common/codec)
target_include_directories(lf_codec PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}> $<BUILD_INTERFACE:${PROJECT_BINARY_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/lightfield>)
target_link_libraries(lf_codec PUBLIC lf_util protobuf::libprotobuf PRIVATE $<BUILD_INTERFACE:lf_warnings> zstd::libzstd_shared PkgConfig::WEBP PkgConfig::AOM)
