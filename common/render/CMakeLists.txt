# lf_render: image type, image I/O (PNG, OpenEXR), error metrics, and the CPU
# light-field renderers. Every .cc in this directory is part of the library, so
# a new renderer file needs no edit to the source list (CONFIGURE_DEPENDS makes
# the build notice it).
#
# Renderer authors: add the libraries your files need as one line each below,
# e.g.  target_link_libraries(lf_render PUBLIC lf_geometry lf_model)
file(GLOB LF_RENDER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(lf_render STATIC ${LF_RENDER_SOURCES})
target_include_directories(lf_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lf_render PUBLIC lf_util glm::glm PRIVATE OpenEXR::OpenEXR PNG::PNG)
target_link_libraries(lf_render PUBLIC lf_geometry lf_model)  # SPP renderer (render_spp*.cc)
target_link_libraries(lf_render PUBLIC lf_geometry lf_model)  # 2SP renderer (render_2sp.cc)
