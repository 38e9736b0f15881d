cmake_minimum_required(VERSION 3.25)
project(ercube VERSION 0.1.0 LANGUAGES CXX)

# Release by default: the simulator and the golden model are both hot loops.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
add_compile_options(-Wall -Wextra -Wpedantic)

option(ERCUBE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(ERCUBE_BUILD_BENCH "Build the benchmarks" ON)

# Every dependency is a Debian package (host/scripts/setup.sh installs them); docs/dependencies.md
# says why each one is here.
find_package(glm REQUIRED)
# Debian's OpenImageIOConfig.cmake lists /usr/include/opencv4 (not installed without OpenCV), so
# OpenImageIO is found through its pkg-config file; it needs Imath's headers.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OIIO REQUIRED IMPORTED_TARGET OpenImageIO)
find_package(Imath REQUIRED)
add_library(ercube_oiio INTERFACE)
target_link_libraries(ercube_oiio INTERFACE PkgConfig::OIIO Imath::Imath)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
# Debian's NIFTIConfig.cmake points at /usr/lib/libznz.so.3.0.0, which the package does not
# install, so the NIfTI-1 I/O library is found directly.
find_path(NIFTI_INCLUDE_DIR nifti1_io.h PATH_SUFFIXES nifti REQUIRED)
find_library(NIFTIIO_LIBRARY niftiio REQUIRED)
find_library(ZNZ_LIBRARY znz REQUIRED)
find_package(ZLIB REQUIRED)
add_library(ercube_nifti INTERFACE)
target_include_directories(ercube_nifti INTERFACE ${NIFTI_INCLUDE_DIR})
target_link_libraries(ercube_nifti INTERFACE ${NIFTIIO_LIBRARY} ${ZNZ_LIBRARY} ZLIB::ZLIB m)
find_package(Threads REQUIRED)

# Paths in #include are written from the repository root ("sim/kernel.h", "host/scene/scene.h").
set(ERCUBE_ROOT ${CMAKE_CURRENT_SOURCE_DIR})

# Linked in the dependency direction host -> rtl_model -> sim.
add_subdirectory(sim)
add_subdirectory(rtl_model)
add_subdirectory(host)

if(ERCUBE_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  add_subdirectory(tests)
endif()
