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

# Faults on a real link: lfserve and lfload in two network namespaces joined by
# a veth pair shaped with tc tbf; mid-stream the link goes down for 3 s, is
# shaped to 1 Mbit/s, lfserve is killed and restarted, and the link is cut for
# good (link_fault_test.sh; issue 14, docs/hardening.md). Skips (77) without
# root or network namespaces; CI runs as root.
# With lfview built, a headless lfview (CPU renderer) streams through the 3 s
# link-down too and must complete.
if(TARGET lfbuild AND TARGET lfserve AND TARGET lfload)
  set(lf_link_fault_view "")
  if(TARGET lfview)
    set(lf_link_fault_view $<TARGET_FILE:lfview>)
  endif()
  add_test(NAME fleet_link_faults
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/link_fault_test.sh $<TARGET_FILE:lfbuild> $<TARGET_FILE:lfserve>
                   $<TARGET_FILE:lfload> ${lf_link_fault_view})
  set_tests_properties(fleet_link_faults PROPERTIES LABELS fleet TIMEOUT 120 SKIP_RETURN_CODE 77)
endif()
