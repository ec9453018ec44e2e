# catchmap's real-time core (C++17, core/) and its Python binding (nanobind), built at
# install by scikit-build-core (pyproject.toml).
cmake_minimum_required(VERSION 3.21)
project(catchmap LANGUAGES NONE)

include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
  message(FATAL_ERROR
    "catchmap: no C++17 compiler found; install one (Debian/Ubuntu: apt-get install g++), "
    "then install catchmap again")
endif()
enable_language(CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

# Eigen (headers only): the system's, or the cmeel-eigen wheel's of the Python that builds
# the package (a build requirement in pyproject.toml).
find_package(Eigen3 3.3 CONFIG QUIET)
if(NOT Eigen3_FOUND)
  find_package(Python 3.11 COMPONENTS Interpreter QUIET)
  if(Python_Interpreter_FOUND)
    execute_process(COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
      OUTPUT_VARIABLE cmeel_prefixes OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
    string(REPLACE ":" ";" cmeel_prefixes "${cmeel_prefixes}")
    list(APPEND CMAKE_PREFIX_PATH ${cmeel_prefixes})
  endif()
  find_package(Eigen3 3.3 CONFIG QUIET)
endif()
if(NOT Eigen3_FOUND)
  message(FATAL_ERROR
    "catchmap: Eigen 3 not found; install it (pip install cmeel-eigen, or Debian/Ubuntu: "
    "apt-get install libeigen3-dev), or name its prefix with -DCMAKE_PREFIX_PATH")
endif()

# The core: one library, no Python. Its floating-point operations stay in their written
# order (no fused multiply-add), so results are the same bit for bit on every machine.
add_library(catchmap_core STATIC core/src/flight.cpp core/src/estimator.cpp core/src/scene.cpp)
target_include_directories(catchmap_core PUBLIC core/include)
target_link_libraries(catchmap_core PUBLIC Eigen3::Eigen)
target_compile_options(catchmap_core PRIVATE -ffp-contract=off -Wall -Wextra)
set_target_properties(catchmap_core PROPERTIES
  POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

# Built on its own (not by the Python install): the core's checks, no Python needed.
if(NOT SKBUILD AND PROJECT_IS_TOP_LEVEL)
  enable_testing()
  add_executable(flight_check core/tests/flight_check.cpp)
  target_link_libraries(flight_check PRIVATE catchmap_core)
  add_test(NAME flight_check COMMAND flight_check)
  add_executable(estimator_check core/tests/estimator_check.cpp)
  target_link_libraries(estimator_check PRIVATE catchmap_core)
  add_test(NAME estimator_check COMMAND estimator_check)
endif()

if(SKBUILD)
  find_package(Python 3.11 COMPONENTS Interpreter Development.Module REQUIRED)
  find_package(nanobind CONFIG REQUIRED)
  nanobind_add_module(_core NB_STATIC core/python/bindings.cpp)
  target_link_libraries(_core PRIVATE catchmap_core)
  install(TARGETS _core LIBRARY DESTINATION catchmap)
  if(SKBUILD_STATE STREQUAL "editable")
    # An editable install builds in place: the module beside the package's sources.
    set_target_properties(_core PROPERTIES
      LIBRARY_OUTPUT_DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/src/catchmap")
  endif()
endif()
