# lfserve (the daemon), lfbuild (model builder) and lftool (inspection tool).
# Each tool's sources are every .cc in its directory; subcommands live in their
# own files (see lftool/commands.h), so parts add commands without touching main.
set(LF_COMMON_LIBS)
foreach(lib lf_util lf_geometry lf_codec lf_acquire lf_render lf_model lf_client)
  if(TARGET ${lib})
    list(APPEND LF_COMMON_LIBS ${lib})
  endif()
endforeach()

# lftool eval-session's parts (bandwidth traces, shaped links, the viewer-log
# reader and quality summaries, subprocesses), a library so the tests link them.
file(GLOB LF_SESSION_EVAL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lftool/session/*.cc)
add_library(lf_session_eval STATIC ${LF_SESSION_EVAL_SOURCES})
target_link_libraries(lf_session_eval PUBLIC ${LF_COMMON_LIBS} nlohmann_json::nlohmann_json Threads::Threads)

file(GLOB LFTOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lftool/*.cc)
add_executable(lftool ${LFTOOL_SOURCES})
target_link_libraries(lftool PRIVATE ${LF_COMMON_LIBS} lf_session_eval)

file(GLOB LFBUILD_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/lfbuild/*.cc)
add_executable(lfbuild ${LFBUILD_SOURCES})
target_link_libraries(lfbuild PRIVATE ${LF_COMMON_LIBS})

if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/lfserve/CMakeLists.txt)
  add_subdirectory(lfserve)
endif()
