# One static library per part; each part's CMakeLists.txt is owned by that part.
add_subdirectory(util)
add_subdirectory(geometry)
add_subdirectory(codec)
add_subdirectory(acquire)
add_subdirectory(render)
add_subdirectory(model)
