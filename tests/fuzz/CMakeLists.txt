# libFuzzer targets for everything that reads user input: the scene parser and the volume readers
# (docs/fuzzing.md). Built only with -DERCUBE_FUZZ=ON and clang (host/scripts/run_fuzzers.sh sets
# both); each target is one fuzz_*.cpp here, its seeds in corpus/<target>/.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "ERCUBE_FUZZ needs clang (libFuzzer), e.g. -DCMAKE_CXX_COMPILER=clang++-14")
endif()

# Sanitizer reports abort (no recovery), so UBSan findings are crashes libFuzzer keeps.
set(ERCUBE_FUZZ_SAN -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g
    -fsanitize-ignorelist=${CMAKE_CURRENT_SOURCE_DIR}/ubsan_ignorelist.txt)

# Only the input-facing sources are rebuilt, instrumented: the volume readers, and the scene parser
# (scene.cpp with what it calls) with toml++ used header-only so the TOML parser is instrumented too
# (the Debian package otherwise links its uninstrumented shared library).
# libniftiio, znzlib, zlib and OpenImageIO/libtiff are the system's uninstrumented libraries.
add_library(ercube_fuzz_volume STATIC
  ${ERCUBE_ROOT}/host/volume/readers.cpp
  ${ERCUBE_ROOT}/host/volume/generators.cpp)
target_include_directories(ercube_fuzz_volume PUBLIC ${ERCUBE_ROOT})
target_compile_options(ercube_fuzz_volume PUBLIC ${ERCUBE_FUZZ_SAN} -fsanitize=fuzzer-no-link)
target_link_options(ercube_fuzz_volume PUBLIC -fsanitize=address,undefined)
target_link_libraries(ercube_fuzz_volume PUBLIC glm::glm ercube_oiio fmt::fmt ercube_nifti ZLIB::ZLIB
                      Threads::Threads)

add_library(ercube_fuzz_scene STATIC ${ERCUBE_ROOT}/host/scene/scene.cpp)
foreach(f util/error.cpp scene/arch.cpp)  # what scene.cpp calls: didYouMean, the [arch] check
  if(EXISTS ${ERCUBE_ROOT}/host/${f})
    target_sources(ercube_fuzz_scene PRIVATE ${ERCUBE_ROOT}/host/${f})
  endif()
endforeach()
target_include_directories(ercube_fuzz_scene PUBLIC ${ERCUBE_ROOT})
target_compile_definitions(ercube_fuzz_scene PUBLIC TOML_HEADER_ONLY=1)
target_compile_options(ercube_fuzz_scene PUBLIC ${ERCUBE_FUZZ_SAN} -fsanitize=fuzzer-no-link)
target_link_options(ercube_fuzz_scene PUBLIC -fsanitize=address,undefined)
target_link_libraries(ercube_fuzz_scene PUBLIC ercube_fuzz_volume glm::glm fmt::fmt)

set(ERCUBE_FUZZ_TARGETS fuzz_scene fuzz_nifti fuzz_den fuzz_raw fuzz_tiff)
foreach(t IN LISTS ERCUBE_FUZZ_TARGETS)
  add_executable(${t} ${t}.cpp)
  target_compile_options(${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(${t} PRIVATE -fsanitize=fuzzer)
endforeach()
foreach(t fuzz_nifti fuzz_den fuzz_raw fuzz_tiff)
  target_link_libraries(${t} PRIVATE ercube_fuzz_volume)
endforeach()
target_link_libraries(fuzz_scene PRIVATE ercube_fuzz_scene)
add_custom_target(fuzzers DEPENDS ${ERCUBE_FUZZ_TARGETS})
