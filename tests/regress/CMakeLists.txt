# tests/regress: `ercube regress` against traces/golden/records.json (ercube regress --update
# rewrites the records on purpose), and proof that the check can fail: a copy of the records
# with one checksum altered, and one with a record removed, must make it exit 1.
add_test(NAME regress.records_match COMMAND ercube regress WORKING_DIRECTORY ${ERCUBE_ROOT})
set_tests_properties(regress.records_match PROPERTIES TIMEOUT 300)
add_test(NAME regress.altered_record_fails
         COMMAND ${CMAKE_COMMAND} -DERCUBE=$<TARGET_FILE:ercube> -DROOT=${ERCUBE_ROOT}
                 -DWORK=${CMAKE_CURRENT_BINARY_DIR}/altered -P ${CMAKE_CURRENT_SOURCE_DIR}/altered_record.cmake)
set_tests_properties(regress.altered_record_fails PROPERTIES TIMEOUT 300)
