# A sharded lfbuild through a real single-node Slurm (slurm_test.sh; issue 13).
# Skipped (exit 77, with the reason) where Slurm cannot start: not root, or
# slurm-wlm / munge not installed (deploy/install-deps.sh installs them).
if(TARGET lfbuild)
  add_test(NAME slurm_sharded_build
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/slurm_test.sh $<TARGET_FILE:lfbuild> ${PROJECT_SOURCE_DIR})
  set_tests_properties(slurm_sharded_build PROPERTIES LABELS slurm TIMEOUT 300 SKIP_RETURN_CODE 77)
endif()
