include(GoogleTest)
# Each area has its own directory of tests with its own CMakeLists.txt.
# LF_TEST_AREAS picks a subset (the TSan tree of deploy/test.sh: protocol;server;client).
set(LF_TEST_AREAS "util;geometry;codec;acquire;render;model;protocol;server;client;tools;fuzz;packaging;slurm;fleet"
    CACHE STRING "The test directories to add (a subset for a partial tree)")
# Our warnings for every test and benchmark target below.
link_libraries(lf_warnings)
set(lf_test_areas_known util geometry codec acquire render model protocol server client tools fuzz packaging slurm fleet)
foreach(area ${LF_TEST_AREAS})
  if(NOT area IN_LIST lf_test_areas_known)
    message(FATAL_ERROR "LF_TEST_AREAS: unknown test area '${area}' (known: ${lf_test_areas_known})")
  endif()
  add_subdirectory(${area})
endforeach()
if(LF_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
