# tests/difftest: `ercube difftest`, random small scenes through the array and the golden model
# (docs/verification.md). The default suite runs 100 cases; the 1000-case run carries the label
# "long" (ctest -L long). Both are seeded: the same cases on every machine.
add_test(NAME difftest.hundred_cases
         COMMAND ercube difftest --seed 1 --count 100 --out ${CMAKE_CURRENT_BINARY_DIR}/hundred)
set_tests_properties(difftest.hundred_cases PROPERTIES TIMEOUT 600)
add_test(NAME difftest.thousand_cases
         COMMAND ercube difftest --seed 1 --count 1000 --out ${CMAKE_CURRENT_BINARY_DIR}/thousand)
set_tests_properties(difftest.thousand_cases PROPERTIES LABELS long TIMEOUT 3600)
# The check must be able to fail: with a bit flipped in every case, cases fail, are shrunk, and
# the written scene fails again under `ercube sim` with the same fault (and passes without it).
add_test(NAME difftest.injected_faults_are_caught_and_shrunk
         COMMAND ${CMAKE_COMMAND} -DERCUBE=$<TARGET_FILE:ercube> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/faults
                 -P ${CMAKE_CURRENT_SOURCE_DIR}/injected_faults.cmake)
set_tests_properties(difftest.injected_faults_are_caught_and_shrunk PROPERTIES TIMEOUT 600)
# The array on two threads against one thread, over random scenes (cycles, every counter, the
# baseplane): long, since every case runs three times (golden, one thread, two threads).
add_test(NAME difftest.threads
         COMMAND ercube difftest --seed 5001 --count 300 --jobs 1 --sim-threads 2 --out ${CMAKE_CURRENT_BINARY_DIR}/threads)
set_tests_properties(difftest.threads PROPERTIES LABELS long TIMEOUT 3600)
