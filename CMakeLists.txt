cmake_minimum_required(VERSION 3.22)
project(fracdem VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

include(CTest)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(xtl REQUIRED)
find_package(xsimd REQUIRED)
find_package(TBB REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
find_package(tomlplusplus REQUIRED)
find_package(CLI11 REQUIRED)
find_package(benchmark REQUIRED)
if(BUILD_TESTING)
  find_package(GTest REQUIRED)
endif()

# Warnings for project code only; dependencies are included as SYSTEM by their imported targets.
add_library(fracdem_warnings INTERFACE)
target_compile_options(fracdem_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wno-unused-parameter)

add_subdirectory(core)
add_subdirectory(kernels)
add_subdirectory(apps)
add_subdirectory(bench)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()
