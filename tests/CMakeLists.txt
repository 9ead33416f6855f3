include(GoogleTest)
# Each area has its own directory of tests with its own CMakeLists.txt.
# LF_TEST_AREAS picks a subset (the TSan tree of deploy/test.sh: protocol;server;client).
set(LF_TEST_AREAS "util;geometry;codec;acquire;render;model;protocol;server;client;tools;fuzz;packaging;slurm;fleet"
    CACHE STRING "The test directories to add (a subset for a partial tree)")
foreach(area ${LF_TEST_AREAS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
if(LF_BUILD_BENCHMARKS AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/bench/CMakeLists.txt)
  add_subdirectory(bench)
endif()
