# Tests of the viewer (lfview). The integration tests start a real lfserve and
# run the lfview binary; they are added only when those targets exist.
if(TARGET lf_view_core)
  add_executable(lfview_core_test lfview_controller_test.cc lfview_core_test.cc lfview_trace_test.cc)
  target_link_libraries(lfview_core_test PRIVATE lf_view_core GTest::gtest_main)
  gtest_discover_tests(lfview_core_test)
endif()

# ---- lftool model: info / verify / recode of model files, the binary.
add_executable(lftool_model_test lftool_model_test.cc)
target_link_libraries(lftool_model_test PRIVATE lf_codec nlohmann_json::nlohmann_json GTest::gtest_main)
target_compile_definitions(lftool_model_test PRIVATE LFTOOL_PATH="$<TARGET_FILE:lftool>")
add_dependencies(lftool_model_test lftool)
gtest_discover_tests(lftool_model_test)

# ---- lfload (issue 7): parsers of outside data, and the binary against a real
# lfserve (synthetic model, 20 clients). Owned by the load part.
if(TARGET lfload AND TARGET lfserve)
  add_executable(lfload_test lfload_test.cc)
  target_link_libraries(lfload_test PRIVATE lfload_lib lf_codec GTest::gtest_main)
  target_compile_definitions(lfload_test PRIVATE
    LFSERVE_BIN="$<TARGET_FILE:lfserve>" LFLOAD_BIN="$<TARGET_FILE:lfload>")
  add_dependencies(lfload_test lfload lfserve)
  gtest_discover_tests(lfload_test DISCOVERY_TIMEOUT 30)
endif()

# ---- lftool eval (issue 7): the tiny grid end to end, bad grids. Owned by the
# load part. Runs the lftool binary, which finds lfbuild, lfserve and lfload
# next to itself in the build tree.
if(TARGET lftool AND TARGET lfbuild AND TARGET lfserve AND TARGET lfload)
  add_executable(lftool_eval_test lftool_eval_test.cc)
  target_link_libraries(lftool_eval_test PRIVATE lf_codec nlohmann_json::nlohmann_json GTest::gtest_main)
  target_compile_definitions(lftool_eval_test PRIVATE LFTOOL_BIN="$<TARGET_FILE:lftool>" LFBUILD_BIN="$<TARGET_FILE:lfbuild>")
  add_dependencies(lftool_eval_test lftool lfbuild lfserve lfload)
  gtest_discover_tests(lftool_eval_test DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)
endif()

# ---- lfview (issue 6): integration against a real lfserve with two small
# models built by lfbuild in the suite's fixture. Owned by the viewer part.
if(TARGET lfview AND TARGET lfserve AND TARGET lfbuild)
  add_executable(lfview_integration_test lfview_integration_test.cc)
  target_link_libraries(lfview_integration_test PRIVATE lf_view_core lf_render lf_util GTest::gtest_main)
  target_compile_definitions(lfview_integration_test PRIVATE
    LFVIEW_BIN="$<TARGET_FILE:lfview>" LFSERVE_BIN="$<TARGET_FILE:lfserve>" LFBUILD_BIN="$<TARGET_FILE:lfbuild>"
    LFVIEW_TEST_MODELS="${CMAKE_CURRENT_BINARY_DIR}/lfview_models")
  add_dependencies(lfview_integration_test lfview lfserve lfbuild)
  set(lfview_test_env "")
  if(LF_SANITIZE STREQUAL "address")
    # The lfview processes these tests start draw through Mesa (EGL, llvmpipe),
    # which leaves 112 bytes in 2 allocations behind in a library it unloads
    # before exit: the stacks have no frame to suppress by name. Leak checking
    # stays on in every other test (lfview's own logic: lfview_core_test,
    # lfview_decode_test); ASan and UBSan stay on here.
    set(lfview_test_env ENVIRONMENT_MODIFICATION "ASAN_OPTIONS=string_append::detect_leaks=0")
  endif()
  gtest_discover_tests(lfview_integration_test DISCOVERY_TIMEOUT 30 PROPERTIES RUN_SERIAL TRUE TIMEOUT 240
    ${lfview_test_env})
endif()

# ---- lfview's decode worker (issue 11): chunks decoded off the render thread,
# the final frame bit-identical to the synchronous path (CPU drawing; the
# integration test's models). Owned by the viewer part.
if(TARGET lf_view_models AND TARGET lfbuild)
  add_executable(lfview_decode_test lfview_decode_test.cc)
  target_link_libraries(lfview_decode_test PRIVATE lf_view_models lf_serve_test_support GTest::gtest_main)
  target_compile_definitions(lfview_decode_test PRIVATE LFBUILD_BIN="$<TARGET_FILE:lfbuild>"
    LFVIEW_TEST_MODELS="${CMAKE_CURRENT_BINARY_DIR}/lfview_models")
  add_dependencies(lfview_decode_test lfbuild)
  gtest_discover_tests(lfview_decode_test DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)
endif()

# ---- lftool eval-session (issue 11): its parsers, quality logic, ground-truth
# cache, relay and netns link; and one short session end to end. Owned by the
# session-quality part.
if(TARGET lf_session_eval)
  add_executable(eval_session_unit_test eval_session_unit_test.cc)
  target_link_libraries(eval_session_unit_test PRIVATE lf_session_eval GTest::gtest_main)
  gtest_discover_tests(eval_session_unit_test DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 60)
endif()
if(TARGET lf_session_eval AND TARGET lftool AND TARGET lfbuild AND TARGET lfserve AND TARGET lfview)
  add_executable(eval_session_test eval_session_test.cc)
  target_link_libraries(eval_session_test PRIVATE lf_render lf_codec nlohmann_json::nlohmann_json GTest::gtest_main)
  target_compile_definitions(eval_session_test PRIVATE LFTOOL_BIN="$<TARGET_FILE:lftool>" LFBUILD_BIN="$<TARGET_FILE:lfbuild>")
  add_dependencies(eval_session_test lftool lfbuild lfserve lfview)
  gtest_discover_tests(eval_session_test DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 180)
endif()

# ---- lftool model verify decodes payloads (issue 14): tiny lfbuild models.
if(TARGET lftool AND TARGET lfbuild)
  add_executable(lftool_verify_test lftool_verify_test.cc)
  target_link_libraries(lftool_verify_test PRIVATE lf_codec lf_util GTest::gtest_main)
  target_compile_definitions(lftool_verify_test PRIVATE LFTOOL_BIN="$<TARGET_FILE:lftool>" LFBUILD_BIN="$<TARGET_FILE:lfbuild>")
  add_dependencies(lftool_verify_test lftool lfbuild)
  gtest_discover_tests(lftool_verify_test DISCOVERY_TIMEOUT 30)
endif()

# ---- --version of the five tools (the codebase issue).
if(TARGET lfbuild AND TARGET lftool AND TARGET lfserve AND TARGET lfview AND TARGET lfload)
  add_executable(tools_version_test tools_version_test.cc)
  target_link_libraries(tools_version_test PRIVATE lf_codec GTest::gtest_main)
  target_compile_definitions(tools_version_test PRIVATE
    LFBUILD_BIN="$<TARGET_FILE:lfbuild>" LFTOOL_BIN="$<TARGET_FILE:lftool>" LFSERVE_BIN="$<TARGET_FILE:lfserve>"
    LFVIEW_BIN="$<TARGET_FILE:lfview>" LFLOAD_BIN="$<TARGET_FILE:lfload>")
  add_dependencies(tools_version_test lfbuild lftool lfserve lfview lfload)
  gtest_discover_tests(tools_version_test DISCOVERY_TIMEOUT 30)
endif()

# ---- lfbuild --shard and lfbuild merge (issue 13): merged == one build, byte for byte.
if(TARGET lfbuild)
  add_executable(lfbuild_shard_test lfbuild_shard_test.cc)
  target_link_libraries(lfbuild_shard_test PRIVATE lf_util GTest::gtest_main)
  target_compile_definitions(lfbuild_shard_test PRIVATE LFBUILD_BIN="$<TARGET_FILE:lfbuild>")
  add_dependencies(lfbuild_shard_test lfbuild)
  gtest_discover_tests(lfbuild_shard_test DISCOVERY_TIMEOUT 30)
endif()
