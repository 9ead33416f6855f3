# lf_render: image type, image I/O (PNG, OpenEXR), error metrics, the frame
# cost model and the CPU light-field renderers (2SP, SPP).
add_library(lf_render STATIC frame_cost.cc image.cc image_io.cc metrics.cc render_2sp.cc render_spp.cc)
target_include_directories(lf_render PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lf_render PUBLIC lf_util lf_geometry lf_model glm::glm
  PRIVATE lf_warnings OpenEXR::OpenEXR PNG::PNG)
