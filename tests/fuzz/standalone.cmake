# tests/CMakeLists.txt adds a fixed list of test areas that does not (yet)
# include "fuzz". Until it does, a build directory picks tests/fuzz up with
#   cmake ... -DCMAKE_PROJECT_lightfield_INCLUDE=<repo>/tests/fuzz/standalone.cmake
# which includes tests/fuzz/CMakeLists.txt at the end of the top-level one
# (deferred execution may not add subdirectories; the binaries then land in the
# build directory's root). Harmless once tests/CMakeLists.txt adds the
# directory itself (it is added once).
function(lf_fuzz_add_directory)
  if(NOT TARGET lf_fuzz_seeds)
    include(${CMAKE_SOURCE_DIR}/tests/fuzz/CMakeLists.txt)
  endif()
endfunction()
cmake_language(DEFER CALL lf_fuzz_add_directory)
