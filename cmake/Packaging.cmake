# Install rules, the CMake package `lightfield`, and the Debian package (CPack).
#
#   cmake --install build --prefix /opt/lf     # binaries, headers, libraries, package config
#   (cd build && cpack -G DEB)                # lightfield_<version>_<arch>.deb
#
# The .deb holds the tools in /usr/bin, lfserve.service (hardened, DynamicUser)
# in /lib/systemd/system, /etc/lfserve/lfserve.toml (a conffile) and an empty
# /var/lib/lfserve/models. The development files (component `dev`) let an
# outside project write
#
#   find_package(lightfield REQUIRED)
#   target_link_libraries(app PRIVATE lightfield::client)
#
# lightfield::client is the streaming client library (client/lib/stream_client.h:
# connect, subscribe with resume, the partial model); it brings lightfield::protocol,
# lightfield::codec and lightfield::util with it. tests/packaging checks both.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

# ---- Tools ------------------------------------------------------------------
set(LF_INSTALLED_TOOLS lfserve lfbuild lftool lfload lftrace)
if(TARGET lfview)
  list(APPEND LF_INSTALLED_TOOLS lfview)
endif()
install(TARGETS ${LF_INSTALLED_TOOLS} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT tools)

# ---- The service ------------------------------------------------------------
# Absolute destinations: these belong where Debian expects them whatever the prefix.
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/lfserve.service DESTINATION /lib/systemd/system COMPONENT tools)
install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/lfserve.toml DESTINATION /etc/lfserve COMPONENT tools)
install(DIRECTORY DESTINATION /var/lib/lfserve/models COMPONENT tools)
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT tools)
install(FILES ${PROJECT_SOURCE_DIR}/protocol/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR}
        RENAME protocol.md COMPONENT tools)

# ---- The client library and what it needs ----------------------------------
set(LF_EXPORTED_LIBS lf_util lf_codec lf_protocol lf_client)
set_target_properties(lf_util PROPERTIES EXPORT_NAME util)
set_target_properties(lf_codec PROPERTIES EXPORT_NAME codec)
set_target_properties(lf_protocol PROPERTIES EXPORT_NAME protocol)
set_target_properties(lf_client PROPERTIES EXPORT_NAME client)
install(TARGETS ${LF_EXPORTED_LIBS} EXPORT lightfieldTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT dev
        INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/lightfield)
set(LF_HEADER_DIR ${CMAKE_INSTALL_INCLUDEDIR}/lightfield)
foreach(dir common/util common/codec protocol client/lib)
  install(DIRECTORY ${PROJECT_SOURCE_DIR}/${dir}/ DESTINATION ${LF_HEADER_DIR}/${dir} COMPONENT dev
          FILES_MATCHING PATTERN "*.h")
endforeach()
# Generated protobuf headers (the .proto files too, for other languages).
install(FILES ${PROJECT_BINARY_DIR}/common/codec/model_header.pb.h DESTINATION ${LF_HEADER_DIR}/common/codec COMPONENT dev)
install(FILES ${PROJECT_BINARY_DIR}/protocol/lfproto.pb.h DESTINATION ${LF_HEADER_DIR}/protocol COMPONENT dev)
install(FILES ${PROJECT_SOURCE_DIR}/common/codec/model_header.proto DESTINATION ${LF_HEADER_DIR}/common/codec COMPONENT dev)
install(FILES ${PROJECT_SOURCE_DIR}/protocol/lfproto.proto DESTINATION ${LF_HEADER_DIR}/protocol COMPONENT dev)

set(LF_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/lightfield)
install(EXPORT lightfieldTargets NAMESPACE lightfield:: DESTINATION ${LF_CMAKE_DIR} COMPONENT dev)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/lightfieldConfig.cmake.in
  ${PROJECT_BINARY_DIR}/lightfieldConfig.cmake INSTALL_DESTINATION ${LF_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/lightfieldConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/lightfieldConfig.cmake ${PROJECT_BINARY_DIR}/lightfieldConfigVersion.cmake
        DESTINATION ${LF_CMAKE_DIR} COMPONENT dev)

# ---- CPack: one .deb --------------------------------------------------------
set(CPACK_PACKAGE_NAME lightfield)
set(CPACK_PACKAGE_VENDOR "lightfield developers")
set(CPACK_PACKAGE_CONTACT "lightfield developers <lightfield@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "Uniformly sampled light fields: build, serve, stream and view (2SP and SPP)")
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEB_COMPONENT_INSTALL OFF)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION net)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
  ${PROJECT_SOURCE_DIR}/deploy/debian/conffiles
  ${PROJECT_SOURCE_DIR}/deploy/debian/postinst
  ${PROJECT_SOURCE_DIR}/deploy/debian/prerm
  ${PROJECT_SOURCE_DIR}/deploy/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
