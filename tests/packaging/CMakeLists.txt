# The .deb and the installed CMake package, end to end (package_test.sh).
foreach(mode deb find)
  add_test(NAME package_${mode}
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package_test.sh ${mode} ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(package_${mode} PROPERTIES LABELS packaging TIMEOUT 600)
endforeach()
