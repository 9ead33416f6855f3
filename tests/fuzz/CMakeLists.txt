# Fuzz targets for every decoder of outside data (DESIGN.md "Testing and
# measuring"). Each fuzz_<name>.cc defines LLVMFuzzerTestOneInput and its seed
# corpus (lf::fuzz::Seeds(), valid inputs made by the real encoders).
#
# Always (any compiler): fuzz_<name>_driver = the target + fuzz_driver_main.cc,
# which runs the seeds, the regression inputs in corpus/<name>/ and a fixed
# number of deterministic mutations; registered with ctest as fuzz_<name>.
#
# LF_FUZZ=ON with clang: also fuzz_<name>, a real libFuzzer binary
# (-fsanitize=fuzzer,address,undefined; the decoder libraries are compiled with
# -fsanitize=fuzzer-no-link,address,undefined so coverage reaches them), and
# the target fuzz_corpus, which writes every seed corpus to
# <build>/fuzz-corpus/<name>/:
#   CC=clang CXX=clang++ cmake -S . -B build-fuzz -DLF_FUZZ=ON -DLF_BUILD_VIEWER=OFF
#   cmake --build build-fuzz --target fuzz_corpus fuzz_spp -j2
#   build-fuzz/tests/fuzz/fuzz_spp build-fuzz/fuzz-corpus/spp -max_total_time=150
set(LF_FUZZ_DIR ${CMAKE_CURRENT_LIST_DIR})
option(LF_FUZZ "Build libFuzzer binaries of the fuzz targets (clang only)" OFF)

set(LF_FUZZ_NAMES frame_decoder messages model_file chunk_decoder two_sphere spp
    image_codec lossy_image av1_image image_io server_config chunk_peek partial_model client_receive build_part)
# lfview's camera traces (client/lfview/camera_trace.h), when the viewer's core is built.
if(TARGET lf_view_core)
  list(APPEND LF_FUZZ_NAMES camera_trace)
  set(LF_FUZZ_EXTRA_camera_trace lf_view_core)
endif()
set(LF_FUZZ_MUTATIONS 2000 CACHE STRING "Deterministic mutations per seed in the ctest drivers")
set(LF_FUZZ_MUTATIONS_image_io 200)  # a temporary file per input, and OpenEXR
set(LF_FUZZ_MUTATIONS_client_receive 100)  # a loopback connection per input
set(LF_FUZZ_MUTATIONS_av1_image 300)  # a libaom decoder per input

set(lf_fuzz_libfuzzer OFF)
if(LF_FUZZ)
  if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    set(lf_fuzz_libfuzzer ON)
    set(LF_FUZZ_SANITIZE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
    # Coverage and sanitizers in the decoders themselves, not only in the targets.
    foreach(lib lf_util lf_geometry lf_codec lf_model lf_render lf_protocol lf_client)
      if(TARGET ${lib})
        target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link ${LF_FUZZ_SANITIZE})
      endif()
    endforeach()
  else()
    message(WARNING "LF_FUZZ=ON needs clang (CMAKE_CXX_COMPILER_ID is ${CMAKE_CXX_COMPILER_ID}): "
                    "only the ctest drivers are built")
  endif()
endif()

add_library(lf_fuzz_seeds STATIC ${LF_FUZZ_DIR}/fuzz_seeds.cc)
target_link_libraries(lf_fuzz_seeds PUBLIC lf_model lf_codec lf_protocol lf_util glm::glm)
target_include_directories(lf_fuzz_seeds PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})

# What each target needs beyond the seeds library. The lfserve config parser and
# lfload's chunk reader are compiled in directly: their libraries carry the
# Asio translation units, which these targets do not need.
set(LF_FUZZ_EXTRA_image_io lf_render)
set(LF_FUZZ_EXTRA_build_part lf_acquire)  # lfbuild merge's part decoder (common/acquire/build_part.h)
set(LF_FUZZ_EXTRA_partial_model lf_client)
set(LF_FUZZ_EXTRA_client_receive lf_client)
set(LF_FUZZ_SOURCES_server_config ${PROJECT_SOURCE_DIR}/server/lfserve/config.cc)
set(LF_FUZZ_EXTRA_server_config PkgConfig::TOMLPP)
set(LF_FUZZ_SOURCES_chunk_peek ${PROJECT_SOURCE_DIR}/client/lfload/chunk_peek.cc)

set(lf_fuzz_corpus_commands)
foreach(name ${LF_FUZZ_NAMES})
  set(srcs ${LF_FUZZ_DIR}/fuzz_${name}.cc ${LF_FUZZ_SOURCES_${name}})
  add_executable(fuzz_${name}_driver ${LF_FUZZ_DIR}/fuzz_driver_main.cc ${srcs})
  target_link_libraries(fuzz_${name}_driver PRIVATE lf_fuzz_seeds ${LF_FUZZ_EXTRA_${name}})
  set(mutations ${LF_FUZZ_MUTATIONS})
  if(DEFINED LF_FUZZ_MUTATIONS_${name})
    set(mutations ${LF_FUZZ_MUTATIONS_${name}})
  endif()
  add_test(NAME fuzz_${name}
           COMMAND fuzz_${name}_driver --mutations ${mutations}
                   --corpus ${LF_FUZZ_DIR}/corpus/${name})
  set_tests_properties(fuzz_${name} PROPERTIES TIMEOUT 120 LABELS fuzz)
  if(lf_fuzz_libfuzzer)
    target_compile_options(fuzz_${name}_driver PRIVATE -fsanitize=fuzzer-no-link ${LF_FUZZ_SANITIZE})
    target_link_options(fuzz_${name}_driver PRIVATE ${LF_FUZZ_SANITIZE})
    add_executable(fuzz_${name} ${srcs})
    target_link_libraries(fuzz_${name} PRIVATE lf_fuzz_seeds ${LF_FUZZ_EXTRA_${name}})
    target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer ${LF_FUZZ_SANITIZE})
    target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer ${LF_FUZZ_SANITIZE})
    list(APPEND lf_fuzz_corpus_commands
         COMMAND fuzz_${name}_driver --write-corpus ${PROJECT_BINARY_DIR}/fuzz-corpus/${name})
  endif()
endforeach()
if(lf_fuzz_libfuzzer)
  target_compile_options(lf_fuzz_seeds PRIVATE -fsanitize=fuzzer-no-link ${LF_FUZZ_SANITIZE})
  add_custom_target(fuzz_corpus ${lf_fuzz_corpus_commands}
                    COMMENT "Writing the seed corpora to ${PROJECT_BINARY_DIR}/fuzz-corpus/<name>")
endif()
