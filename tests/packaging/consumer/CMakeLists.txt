# An outside project: uses the installed lightfield package, nothing of the
# source tree. tests/packaging/package_test.sh configures, builds and runs it.
cmake_minimum_required(VERSION 3.25)
project(lightfield_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(lightfield 0.1 REQUIRED)
add_executable(lf_fetch fetch.cc)
target_link_libraries(lf_fetch PRIVATE lightfield::client)
