# Runs `ercube regress` on a temporary copy of the records: once with one scene's baseplane
# checksum altered, once with one scene's cycle count altered, and once with a scene's record
# removed; each must exit 1 and name the scene. Needs -DERCUBE, -DROOT, -DWORK.
set(records ${ROOT}/traces/golden/records.json)
set(scenes ${ROOT}/traces/scenes/regress)
file(READ ${records} text)
string(JSON first MEMBER "${text}" 0)
file(MAKE_DIRECTORY ${WORK})

function(expect_failure label modified)
  set(copy ${WORK}/${label}.json)
  file(WRITE ${copy} "${modified}")
  execute_process(COMMAND ${ERCUBE} regress --records ${copy} --scenes ${scenes}
                  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 1)
    message(FATAL_ERROR "${label}: ercube regress exited ${rc}, expected 1\n${out}\n${err}")
  endif()
  if(NOT out MATCHES "DIFF +${first}:")
    message(FATAL_ERROR "${label}: the output does not name ${first}\n${out}")
  endif()
  message(STATUS "${label}: exit 1 as expected")
endfunction()

string(JSON checksum GET "${text}" ${first} baseplane_checksum)
string(JSON altered SET "${text}" ${first} baseplane_checksum "\"0000000000000000\"")
expect_failure(checksum "${altered}")
string(JSON cycles GET "${text}" ${first} cycles)
math(EXPR cycles "${cycles} + 1")
string(JSON altered SET "${text}" ${first} cycles ${cycles})
expect_failure(cycles "${altered}")
string(JSON altered REMOVE "${text}" ${first})
expect_failure(missing "${altered}")

# And the unmodified copy passes (the failures above are the alterations, not the scenes).
file(WRITE ${WORK}/same.json "${text}")
execute_process(COMMAND ${ERCUBE} regress --records ${WORK}/same.json --scenes ${scenes} RESULT_VARIABLE rc OUTPUT_VARIABLE out)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "unmodified copy: ercube regress exited ${rc}\n${out}")
endif()
