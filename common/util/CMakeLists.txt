add_library(lf_util STATIC checksum.cc file.cc flags.cc log.cc parallel.cc progress.cc)
target_include_directories(lf_util PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/lightfield>)
target_link_libraries(lf_util PUBLIC Threads::Threads nlohmann_json::nlohmann_json)
