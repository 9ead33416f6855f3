# Google Benchmark executables: built with the normal build, run by hand (never
# registered with ctest). Pattern: one executable per bench file group,
#   lf_add_bench(<name> SOURCES <files...> LIBS <libraries...>)
# then `build/tests/bench/<name> --benchmark_format=json` (see the README).
function(lf_add_bench name)
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  # One translation unit per file even in unity builds: geometry_bench's HEALPix
  # and S2 files each define `uint64`, and a benchmark gains nothing from batching.
  set_target_properties(${name} PROPERTIES UNITY_BUILD OFF)
  target_link_libraries(${name} PRIVATE ${B_LIBS} benchmark::benchmark benchmark::benchmark_main)
endfunction()

# ---- geometry: point -> patch (vs HEALPix and S2), patch-map raster ----------
# HEALPix's and S2's headers both define `uint64`: each has its own translation
# unit in the one executable, so the comparison runs side by side.
set(GEOM_BENCH_SOURCES geometry_bench.cc)
set(GEOM_BENCH_LIBS lf_geometry lf_util)
set(GEOM_BENCH_DEFS)
pkg_check_modules(HEALPIX IMPORTED_TARGET healpix_cxx)
if(HEALPIX_FOUND)
  list(APPEND GEOM_BENCH_SOURCES geometry_bench_healpix.cc)
  list(APPEND GEOM_BENCH_LIBS PkgConfig::HEALPIX)
endif()
find_path(S2_INCLUDE_DIR s2/s2cell_id.h)
find_library(S2_LIBRARY s2)
if(S2_INCLUDE_DIR AND S2_LIBRARY)
  list(APPEND GEOM_BENCH_SOURCES geometry_bench_s2.cc)
  list(APPEND GEOM_BENCH_LIBS ${S2_LIBRARY})
endif()
lf_add_bench(geometry_bench SOURCES ${GEOM_BENCH_SOURCES} LIBS ${GEOM_BENCH_LIBS})
if(S2_INCLUDE_DIR AND S2_LIBRARY)
  target_include_directories(geometry_bench PRIVATE ${S2_INCLUDE_DIR})
endif()

# Other parts: add your group below with lf_add_bench(...).

# ---- acquire: Embree tracer ray throughput, ground-truth frames --------------
lf_add_bench(acquire_bench SOURCES acquire_bench.cc LIBS lf_acquire lf_render lf_util)

# ---- 2SP renderer (owned by the 2SP part) -----------------------------------
lf_add_bench(render_2sp_bench SOURCES render_2sp_bench.cc LIBS lf_render lf_acquire lf_model)

# ---- SPP: 512x512 render speed per kernel, with and without depth correction --
lf_add_bench(render_spp_bench SOURCES render_spp_bench.cc LIBS lf_render lf_acquire lf_model)

# ---- SPP codec comparison (not a benchmark, not in ctest): ours vs per-image
# JPEG (libjpeg-turbo) and WebP (libwebp) on the same pencil images -----------
find_package(JPEG)
pkg_check_modules(WEBP_COMPARE IMPORTED_TARGET libwebp)
pkg_check_modules(JXL_COMPARE IMPORTED_TARGET libjxl)
if(JPEG_FOUND AND WEBP_COMPARE_FOUND AND JXL_COMPARE_FOUND)
  add_executable(spp_codec_compare spp_codec_compare.cc)
  target_link_libraries(spp_codec_compare PRIVATE lf_acquire lf_model lf_codec lf_util JPEG::JPEG PkgConfig::WEBP_COMPARE
    PkgConfig::JXL_COMPARE)
endif()

# ---- 2SP chunk decode speed: coding 1 (plain + zstd) vs coding 2 (rANS) ------
lf_add_bench(two_sphere_decode_bench SOURCES two_sphere_decode_bench.cc LIBS lf_model lf_codec lf_util)

# ---- codec: VQ training and encoding (docs/model-files.md) -------------------
lf_add_bench(codec_bench SOURCES codec_bench.cc LIBS lf_codec)
