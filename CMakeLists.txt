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
find_package(OpenImageIO REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tomlplusplus REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(NIFTI REQUIRED)
find_package(Threads REQUIRED)

# Paths in #include are written from the repository root ("sim/kernel.h", "host/scene.h").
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
