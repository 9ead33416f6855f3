# lfview: the remote viewer (GLFW/OpenGL window and headless EGL/CPU mode).
#
#   lf_view_core  no GL: frame-rate controller, orbit camera, bitmap font,
#                 JSON frame log, --simulate-cost schedule, camera traces,
#                 view-update policy (unit-tested)
#   lf_view_gl    GL context (EGL surfaceless / GLFW), shaders, render targets,
#                 overlay
#   lf_view_models the model views (2SP, SPP: decoding on a worker thread,
#                 CPU and GL drawing; unit-tested with the CPU path)
#   lfview        the binary (needs lf_client, lf_model, lf_render)
#   lftrace       camera traces: generate the shipped ones, check a file
find_package(glm REQUIRED)
add_library(lf_view_core STATIC
  bitmap_font.cc camera_trace.cc camera_trace_gen.cc frame_log.cc orbit_camera.cc sim_cost.cc)
target_link_libraries(lf_view_core PUBLIC lf_util glm::glm PRIVATE lf_warnings)

# lftrace: writes the shipped camera traces (tools/eval/traces/) and checks traces.
add_executable(lftrace lftrace.cc)
target_link_libraries(lftrace PRIVATE lf_view_core lf_util lf_warnings)

if(NOT LF_BUILD_VIEWER)
  return()
endif()

find_package(glfw3 3.3 REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(PkgConfig REQUIRED)
pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)

add_library(lf_view_gl STATIC gl_context.cc gl_util.cc)
target_link_libraries(lf_view_gl PUBLIC lf_view_core lf_render PkgConfig::EPOXY glfw OpenGL::EGL PRIVATE lf_warnings)

find_package(Threads REQUIRED)
add_library(lf_view_models STATIC view_common.cc tsp_view.cc spp_view.cc model_background.cc)
target_link_libraries(lf_view_models PUBLIC lf_view_gl lf_view_core lf_client lf_render lf_model lf_util Threads::Threads
  PRIVATE lf_warnings)

add_executable(lfview main.cc viewer.cc)
target_link_libraries(lfview PRIVATE lf_view_models lf_view_gl lf_view_core lf_client lf_render lf_model lf_util lf_warnings)
