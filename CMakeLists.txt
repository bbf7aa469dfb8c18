cmake_minimum_required(VERSION 3.18)
project(posegen LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

include(GNUInstallDirs)
find_package(Torch REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
find_package(GIF REQUIRED)
find_package(ZLIB REQUIRED)
# oneDNN (Debian's libdnnl-dev, the library libtorch itself links): its fp32 sgemm for the
# models' inference GEMMs (src/models/dense.h).
find_path(DNNL_INCLUDE_DIR dnnl.h REQUIRED)
find_library(DNNL_LIBRARY dnnl REQUIRED)
# Gloo's headers (Debian's libgloo-dev): libtorch's c10d ProcessGroupGloo includes them; the
# library itself comes with libtorch. For `train --workers` (src/training/distributed.h).
find_path(GLOO_INCLUDE_DIR gloo/algorithm.h REQUIRED)
# glibc's vector maths library (libc6-dev): AVX-512 exp and tanh for the fused GRU gates
# (src/models/dense.cpp); optional, without it the gates run as libtorch's ops.
find_library(MVEC_LIBRARY mvec)

# The built-in skeletons are JSON files compiled into the binary, so the
# JSON stays the single source of truth.
file(READ ${CMAKE_SOURCE_DIR}/skeletons/humanact12.json HUMANACT12_SKELETON_JSON)
file(READ ${CMAKE_SOURCE_DIR}/skeletons/ntu25.json NTU25_SKELETON_JSON)
configure_file(src/skeleton/builtin_skeletons.h.in
               ${CMAKE_BINARY_DIR}/generated/builtin_skeletons.h @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${CMAKE_SOURCE_DIR}/skeletons/humanact12.json ${CMAKE_SOURCE_DIR}/skeletons/ntu25.json)

# The training presets are JSON files too (configs/NAME.json), compiled in the same way, so that
# `posegen train --preset NAME` needs no source tree and --config FILE reads the same format.
file(GLOB POSEGEN_PRESET_FILES CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/configs/*.json)
set(POSEGEN_PRESET_ENTRIES "")
foreach(preset_file ${POSEGEN_PRESET_FILES})
  get_filename_component(preset_name ${preset_file} NAME_WE)
  file(READ ${preset_file} preset_json)
  string(APPEND POSEGEN_PRESET_ENTRIES "    {\"${preset_name}\", R\"posegen_json(${preset_json})posegen_json\"},\n")
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${preset_file})
endforeach()
configure_file(src/models/builtin_presets.h.in ${CMAKE_BINARY_DIR}/generated/builtin_presets.h @ONLY)
# Where `cmake --install` puts the bundled models and web bundle (src/util/files.h data_dir).
set(POSEGEN_INSTALLED_DATA_DIR ${CMAKE_INSTALL_FULL_DATADIR}/posegen)
configure_file(src/util/installed_paths.h.in ${CMAKE_BINARY_DIR}/generated/installed_paths.h @ONLY)

# Batches of sources compiled as one (CMake's unity build): every translation unit pays about 13 s
# to load libtorch's precompiled headers and again compiles the same inline libtorch code, so a
# clean build on 2 cores took 17.8 min one file at a time and 8.4 min in batches of 8. Pass
# -DCMAKE_UNITY_BUILD=OFF for one file at a time (a faster rebuild after editing one source).
if(NOT DEFINED CMAKE_UNITY_BUILD)
  set(CMAKE_UNITY_BUILD ON)
endif()
if(NOT DEFINED CMAKE_UNITY_BUILD_BATCH_SIZE)
  set(CMAKE_UNITY_BUILD_BATCH_SIZE 8)
endif()

file(GLOB_RECURSE POSEGEN_LIB_SOURCES CONFIGURE_DEPENDS src/*.cpp)
list(FILTER POSEGEN_LIB_SOURCES EXCLUDE REGEX ".*/src/cli/main\\.cpp$")
list(FILTER POSEGEN_LIB_SOURCES EXCLUDE REGEX ".*/src/python/.*")
# Linked into the programs alone, with tcmalloc (posegen_use_tcmalloc below).
list(FILTER POSEGEN_LIB_SOURCES EXCLUDE REGEX ".*/src/util/tcmalloc_pages\\.cpp$")
add_library(posegen_core STATIC ${POSEGEN_LIB_SOURCES})
# Position-independent, so that the Python module (a shared object) can link the same library.
set_target_properties(posegen_core PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_include_directories(posegen_core PUBLIC $<BUILD_INTERFACE:${CMAKE_SOURCE_DIR}/src>
                           $<BUILD_INTERFACE:${CMAKE_BINARY_DIR}/generated>
                           $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/posegen>)
target_include_directories(posegen_core PRIVATE ${DNNL_INCLUDE_DIR} ${GLOO_INCLUDE_DIR})
target_link_libraries(posegen_core PUBLIC ${TORCH_LIBRARIES} nlohmann_json::nlohmann_json
                      PkgConfig::CAIRO GIF::GIF ZLIB::ZLIB ${DNNL_LIBRARY})
if(MVEC_LIBRARY AND CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  target_link_libraries(posegen_core PUBLIC ${MVEC_LIBRARY})
  # PUBLIC although only src/util/simd.h reads it: a precompiled header is only used with
  # the macros it was built with, and the other targets reuse posegen_core's (below).
  target_compile_definitions(posegen_core PUBLIC POSEGEN_HAVE_MVEC)
endif()
target_compile_options(posegen_core PRIVATE -Wall -Wextra)
# Nearly every source includes libtorch's headers, and parsing them was most of a clean build
# (about 17 of the 22 minutes of a fresh-clone test run on 2 cores): parse them once per target.
option(POSEGEN_PRECOMPILED_HEADERS "Precompile libtorch's headers" ON)
if(POSEGEN_PRECOMPILED_HEADERS)
  target_precompile_headers(posegen_core PRIVATE <torch/torch.h> <nlohmann/json.hpp>)
endif()
# The other targets (the CLI, the Python module, the tests, the benchmarks) use posegen_core's
# precompiled headers rather than building their own (about a minute each). GCC only takes a
# precompiled header built with the same -fPIC setting (executables default to -fPIE), hence
# the option.
function(posegen_reuse_precompiled_headers target)
  if(POSEGEN_PRECOMPILED_HEADERS)
    target_compile_options(${target} PRIVATE -fPIC)
    target_precompile_headers(${target} REUSE_FROM posegen_core)
  endif()
endfunction()
# The source tree, for the bundled models and web/dist (src/util/files.h data_dir) and the tests'
# own files; a program built against an installed posegen does not see it.
target_compile_definitions(posegen_core PUBLIC
  $<BUILD_INTERFACE:POSEGEN_SOURCE_DIR="${CMAKE_SOURCE_DIR}">)

# tcmalloc (Debian's libgoogle-perftools-dev) serves the programs' heap: a training step allocates
# and frees thousands of tensors, and glibc's path for the 64-byte aligned blocks libtorch asks for
# cost about 6% of the `a2m` step (tcmalloc makes the step 4% faster). Programs only:
# a library loaded into another process (the Python module) must keep that process's malloc.
# Under tcmalloc retain_freed_memory's glibc settings (src/util/threads.h) are no-ops; its own
# release of freed pages is turned off by src/util/tcmalloc_pages.cpp, linked with it.
option(POSEGEN_TCMALLOC "Link posegen's programs with tcmalloc where it is installed" ON)
find_library(TCMALLOC_LIBRARY tcmalloc_minimal)
find_path(TCMALLOC_INCLUDE_DIR gperftools/malloc_extension.h)
function(posegen_use_tcmalloc target)
  if(POSEGEN_TCMALLOC AND TCMALLOC_LIBRARY)
    # --no-as-needed (Debian's default, not every linker's): malloc must resolve to tcmalloc's
    # even in a program that calls nothing of it by name.
    target_link_libraries(${target} PRIVATE -Wl,--no-as-needed ${TCMALLOC_LIBRARY})
    if(TCMALLOC_INCLUDE_DIR)
      target_sources(${target} PRIVATE ${CMAKE_SOURCE_DIR}/src/util/tcmalloc_pages.cpp)
      target_include_directories(${target} PRIVATE ${TCMALLOC_INCLUDE_DIR})
    endif()
  endif()
endfunction()
if(POSEGEN_TCMALLOC AND NOT TCMALLOC_LIBRARY)
  message(STATUS "tcmalloc not found (libgoogle-perftools-dev): the programs use glibc's malloc")
endif()

add_executable(posegen src/cli/main.cpp)
target_link_libraries(posegen PRIVATE posegen_core CLI11::CLI11)
posegen_reuse_precompiled_headers(posegen)
posegen_use_tcmalloc(posegen)

# The `posegen` Python module (src/python/module.cpp) from Debian's pybind11-dev, built for
# Debian's python3 (the one with python3-numpy and python3-torch), not whichever python3 is first
# on PATH. It lands in build/python (PYTHONPATH=build/python), and `cmake --install` puts it on
# Debian python3's path under the prefix.
option(POSEGEN_PYTHON "Build the posegen Python module" ON)
if(POSEGEN_PYTHON)
  if(NOT DEFINED PYTHON_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(PYTHON_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(pybind11 CONFIG)
  if(pybind11_FOUND)
    pybind11_add_module(posegen_python src/python/module.cpp)
    set_target_properties(posegen_python PROPERTIES OUTPUT_NAME posegen
                          LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python)
    target_link_libraries(posegen_python PRIVATE posegen_core)
    posegen_reuse_precompiled_headers(posegen_python)
    # Where Debian's python3 looks under a prefix: /usr/local/lib/python3.11/dist-packages.
    install(TARGETS posegen_python LIBRARY DESTINATION
            ${CMAKE_INSTALL_LIBDIR}/python${PYTHON_VERSION_MAJOR}.${PYTHON_VERSION_MINOR}/dist-packages)
  else()
    message(WARNING "pybind11 not found (apt-get install pybind11-dev): the Python module is not built")
  endif()
endif()

# `cmake --install build --prefix PREFIX`: the CLI, the library with its headers and a CMake
# package (find_package(posegen) gives posegen::core; tests/install builds a program on it), and
# the bundled models under PREFIX/share/posegen, which the installed CLI and library fall back
# to once the source tree is gone.
set_target_properties(posegen_core PROPERTIES EXPORT_NAME core)
install(TARGETS posegen RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(TARGETS posegen_core EXPORT posegenTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(DIRECTORY src/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/posegen FILES_MATCHING PATTERN "*.h"
        PATTERN cli EXCLUDE PATTERN python EXCLUDE)
install(EXPORT posegenTargets NAMESPACE posegen:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/posegen)
install(FILES cmake/posegenConfig.cmake DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/posegen)
install(DIRECTORY models/ DESTINATION ${CMAKE_INSTALL_DATADIR}/posegen/models)
install(FILES web/dist/three.iife.js DESTINATION ${CMAKE_INSTALL_DATADIR}/posegen/web/dist OPTIONAL)

option(POSEGEN_TESTS "Build the tests" ON)
if(POSEGEN_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

option(POSEGEN_BENCH "Build the benchmarks" ON)
if(POSEGEN_BENCH)
  find_package(benchmark QUIET)
  if(benchmark_FOUND)
    add_subdirectory(bench)
  endif()
endif()
