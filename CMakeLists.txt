cmake_minimum_required(VERSION 3.20)
# C is enabled so that FindHDF5 can probe the C wrapper.
project(filmcolor VERSION 0.1.0 LANGUAGES C CXX)

option(FILMCOLOR_BUILD_TESTS "Build the GoogleTest suite" ON)
option(FILMCOLOR_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(FILMCOLOR_NATIVE "Compile for the build machine's CPU (-march=native)" OFF)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(yaml-cpp REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
# FLANN through its CMake config (flann::flann_cpp), not pkg-config, which
# drags in the MPI build of HDF5; its headers need liblz4.
find_package(flann CONFIG REQUIRED)
find_library(FILMCOLOR_LZ4 lz4 REQUIRED)
# OpenCV: only core and imgproc, for drawing the figures (Debian's
# libopencv-{core,imgproc}-dev, which ship no CMake config; the full
# libopencv-dev would pull in every module).  Not imgcodecs: it links 139
# libraries (GDAL, gdcm, ...) whose loading cost ~175 ms at every start.
find_path(FILMCOLOR_OPENCV_INCLUDE_DIR opencv2/core.hpp PATH_SUFFIXES opencv4 REQUIRED)
add_library(filmcolor_opencv INTERFACE)
foreach(module core imgproc)
  find_library(FILMCOLOR_OPENCV_${module} opencv_${module} REQUIRED)
  target_link_libraries(filmcolor_opencv INTERFACE ${FILMCOLOR_OPENCV_${module}})
endforeach()
target_include_directories(filmcolor_opencv SYSTEM INTERFACE ${FILMCOLOR_OPENCV_INCLUDE_DIR})
# Image files: libpng, libtiff, libjpeg-turbo (Debian's libpng-dev, libtiff-dev,
# libjpeg62-turbo-dev) through CMake's own find modules (common/io/image_codecs.h).
find_package(PNG REQUIRED)
find_package(ZLIB REQUIRED)  # CRC-32 of run manifests (zlib1g-dev, which libpng-dev needs)
find_package(TIFF REQUIRED)
find_package(JPEG REQUIRED)

# libdeflate (Debian's libdeflate-dev): whole-buffer deflate for compressing
# and decompressing HDF5 chunks on all threads (common/io/hdf5_chunks.h).
find_path(FILMCOLOR_DEFLATE_INCLUDE_DIR libdeflate.h REQUIRED)
find_library(FILMCOLOR_DEFLATE deflate REQUIRED)

# HDF5 (serial C library) as one target.
add_library(filmcolor_hdf5 INTERFACE)
target_link_libraries(filmcolor_hdf5 INTERFACE ${HDF5_C_LIBRARIES})
target_include_directories(filmcolor_hdf5 SYSTEM INTERFACE ${HDF5_C_INCLUDE_DIRS})
target_compile_definitions(filmcolor_hdf5 INTERFACE ${HDF5_C_DEFINITIONS})

# Warnings live in one INTERFACE target (every target links it).
add_library(filmcolor_warnings INTERFACE)
target_compile_options(filmcolor_warnings INTERFACE
  -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion)
if(FILMCOLOR_NATIVE)
  add_compile_options(-march=native)
endif()

# libFuzzer build (tests/fuzz; scripts/fuzz.sh, and scripts/sanitize.sh, whose
# tests run in the same build): clang only (Debian's clang, libclang-rt-14-dev,
# libomp-dev).  Everything is compiled with libFuzzer's coverage
# instrumentation and AddressSanitizer + UndefinedBehaviorSanitizer (undefined
# behaviour aborts, so a fuzzer or a test sees it); the fuzz_<target> programs
# link libFuzzer's main, every other program runs as usual, sanitized
# (tests/fuzz/CMakeLists.txt).  Optimisation and debug info: the build type's.
option(FILMCOLOR_FUZZ "Build the libFuzzer programs fuzz_<target> (clang; -fsanitize=fuzzer,address,undefined)" OFF)
if(FILMCOLOR_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "FILMCOLOR_FUZZ needs clang for libFuzzer: configure with CC=clang CXX=clang++")
  endif()
  set(FILMCOLOR_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=undefined)
  add_compile_options(-fsanitize=fuzzer-no-link ${FILMCOLOR_FUZZ_SANITIZERS} -fno-omit-frame-pointer)
  add_link_options(${FILMCOLOR_FUZZ_SANITIZERS})
endif()

add_subdirectory(common)
add_subdirectory(lutgen)
add_subdirectory(invert)

if(FILMCOLOR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  add_subdirectory(tests)
endif()
if(FILMCOLOR_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()
