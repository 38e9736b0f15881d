# host/: the driver, in rooms along the data flow scene -> frame -> golden / array / reference ->
# images -> report (docs/architecture.md, "Folders"). Depends on rtl_model/ (and through it sim/).

# The golden model, a library of its own: the frame (geometry, ray plan, tables, space-leaping
# table) and the renderer. It links GLM, the numeric formats and fmt (its error messages), and not
# toml++, OpenImageIO, CLI11 or the array: tests/host/golden/ builds a test against it alone, so
# the linker refuses any call into a compiled function of the rest of ercube (header-only code,
# like the `Error` type and the thread team, it cannot see).
file(GLOB ERCUBE_GOLDEN_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/frame/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/golden/*.cpp)
add_library(ercube_golden STATIC ${ERCUBE_GOLDEN_SOURCES})
target_include_directories(ercube_golden PUBLIC ${ERCUBE_ROOT})
target_link_libraries(ercube_golden PUBLIC ercube_numerics glm::glm fmt::fmt Threads::Threads)
# The golden model's batched rows (BatchedRows in golden.cpp) compare and select doubles; without
# trapping math GCC may turn those selects into vector blends. No result depends on FP exceptions.
set_source_files_properties(golden/golden.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)

# Everything else: the command line, scenes, volumes, baselines, the array's driver, outputs, tools.
set(ERCUBE_HOST_ROOMS cli scene volume baselines driver output tools util)
set(ERCUBE_HOST_SOURCES)
foreach(room IN LISTS ERCUBE_HOST_ROOMS)
  file(GLOB room_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${room}/*.cpp)
  list(APPEND ERCUBE_HOST_SOURCES ${room_sources})
endforeach()
list(REMOVE_ITEM ERCUBE_HOST_SOURCES ${CMAKE_CURRENT_SOURCE_DIR}/cli/main.cpp)
add_library(ercube_host STATIC ${ERCUBE_HOST_SOURCES})
target_include_directories(ercube_host PUBLIC ${ERCUBE_ROOT})
target_link_libraries(ercube_host PUBLIC ercube_golden ercube_rtl glm::glm ercube_oiio CLI11::CLI11
                      tomlplusplus::tomlplusplus fmt::fmt nlohmann_json::nlohmann_json ercube_nifti
                      Threads::Threads)
# ercube regress finds traces/ in the source tree when not run from the repository root.
target_compile_definitions(ercube_host PRIVATE ERCUBE_SOURCE_DIR="${ERCUBE_ROOT}")

add_executable(ercube cli/main.cpp)
target_link_libraries(ercube PRIVATE ercube_host)

if(ERCUBE_BUILD_BENCH)
  add_subdirectory(bench)
endif()
