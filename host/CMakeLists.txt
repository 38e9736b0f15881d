# host/: the driver. Scene and volume loading, the golden model, the double-precision reference,
# the warp, reports and the command line. Depends on rtl_model/ (and through it sim/).
set(ERCUBE_HOST_ROOMS cli scene volume frame golden baselines driver output tools util)
set(ERCUBE_HOST_SOURCES)
foreach(room IN LISTS ERCUBE_HOST_ROOMS)
  file(GLOB room_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${room}/*.cpp)
  list(APPEND ERCUBE_HOST_SOURCES ${room_sources})
endforeach()
list(REMOVE_ITEM ERCUBE_HOST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cli/main.cpp)
add_library(ercube_host STATIC ${ERCUBE_HOST_SOURCES})
target_include_directories(ercube_host PUBLIC ${ERCUBE_ROOT})
target_link_libraries(ercube_host PUBLIC ercube_rtl glm::glm ercube_oiio CLI11::CLI11
                      tomlplusplus::tomlplusplus fmt::fmt nlohmann_json::nlohmann_json ercube_nifti
                      Threads::Threads)
# ercube regress finds traces/ in the source tree when not run from the repository root.
target_compile_definitions(ercube_host PRIVATE ERCUBE_SOURCE_DIR="${ERCUBE_ROOT}")

add_executable(ercube cli/main.cpp)
target_link_libraries(ercube PRIVATE ercube_host)

if(ERCUBE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
# The golden model's batched rows (BatchedRows in golden.cpp) compare and select doubles; without
# trapping math GCC may turn those selects into vector blends. No result depends on FP exceptions.
set_source_files_properties(golden/golden.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
