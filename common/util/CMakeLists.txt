add_library(lf_util STATIC checksum.cc file.cc flag_groups.cc flags.cc host_port.cc log.cc parallel.cc progress.cc subcommands.cc
  version.cc)
# The one place the version reaches the code (every tool's --version).
set_source_files_properties(version.cc PROPERTIES COMPILE_DEFINITIONS "LF_VERSION=\"${PROJECT_VERSION}\"")
target_include_directories(lf_util PUBLIC $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/lightfield>)
target_link_libraries(lf_util PUBLIC Threads::Threads nlohmann_json::nlohmann_json PRIVATE $<BUILD_INTERFACE:lf_warnings>)
