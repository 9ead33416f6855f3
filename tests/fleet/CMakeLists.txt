# A serving fleet: three lfserve behind Debian's HAProxy on loopback, 200
# lfload clients, one server killed and one drained mid-stream (fleet_test.sh;
# issue 13, docs/fleet.md). Fails (does not skip) without haproxy: CI installs
# it from deploy/install-deps.sh.
if(TARGET lfbuild AND TARGET lfserve AND TARGET lfload)
  add_test(NAME fleet_haproxy_failover
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/fleet_test.sh $<TARGET_FILE:lfbuild> $<TARGET_FILE:lfserve>
                   $<TARGET_FILE:lfload> ${PROJECT_SOURCE_DIR})
  set_tests_properties(fleet_haproxy_failover PROPERTIES LABELS fleet TIMEOUT 180)
endif()
