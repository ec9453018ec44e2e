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

# The core: one library, no Python. Its floating-point operations stay in their written
# order (no fused multiply-add), so results are the same bit for bit on every machine.
add_library(catchmap_core STATIC core/src/flight.cpp)
target_include_directories(catchmap_core PUBLIC core/include)
target_compile_options(catchmap_core PRIVATE -ffp-contract=off -Wall -Wextra)
set_target_properties(catchmap_core PROPERTIES
  POSITION_INDEPENDENT_CODE ON CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

# Built on its own (not by the Python install): the core's checks, no Python needed.
if(NOT SKBUILD AND PROJECT_IS_TOP_LEVEL)
  enable_testing()
  add_executable(flight_check core/tests/flight_check.cpp)
  target_link_libraries(flight_check PRIVATE catchmap_core)
  add_test(NAME flight_check COMMAND flight_check)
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
