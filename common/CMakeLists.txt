# One static library per part; each part's CMakeLists.txt is owned by that part.
foreach(part util geometry codec acquire render model)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${part}/CMakeLists.txt)
    add_subdirectory(${part})
  endif()
endforeach()
