# lf_render: image type, image I/O (PNG, OpenEXR), error metrics, and the CPU
# light-field renderers. Every .cc in this directory is part of the library, so
# a new renderer file needs no edit here (re-run cmake or let CONFIGURE_DEPENDS
# notice it). Extra dependencies a renderer needs: add them with
# target_link_libraries(lf_render PUBLIC ...) lines below, one per part.
file(GLOB LF_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(lf_render STATIC ${LF_RENDER_SOURCES})
target_include_directories(lf_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lf_render PUBLIC lf_util glm::glm PRIVATE OpenEXR::OpenEXR PNG::PNG)
# Renderers on top of the geometry core and the models:
# (checked by directory, since common/model is added after common/render).
foreach(part geometry model codec)
  if(EXISTS ${PROJECT_SOURCE_DIR}/common/${part}/CMakeLists.txt)
    target_link_libraries(lf_render PUBLIC lf_${part})
  endif()
endforeach()
