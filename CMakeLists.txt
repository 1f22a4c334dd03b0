cmake_minimum_required(VERSION 3.25)
# flags of the Release build given on the first configure's command line are the user's: keep them
if(DEFINED CACHE{CMAKE_CXX_FLAGS_RELEASE})
  set(CARGOTWIN_RELEASE_FLAGS_SET ON CACHE INTERNAL "")
endif()
project(cargotwin VERSION 0.1.0 LANGUAGES C CXX)

# cargotwin: a physics-backed digital twin of the cargoservice hold.
# folders are libraries; dependencies point one way: sim <- robot <- hold <- wenv <- scenarios, sim <- render <- scenarios,
# scenarios <- serve (the live web view) <- app (the command); sim <- wire (the QAK wire over TCP).

option(CARGOTWIN_BUILD_TESTS "build the Catch2 test suite" ON)
option(CARGOTWIN_WITH_RENDER "build the OSMesa renderer (off: a null backend, no OpenGL)" ON)
option(CARGOTWIN_SANITIZE "build every target with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(CARGOTWIN_FUZZ "build the libFuzzer targets of tests/fuzz (clang; implies CARGOTWIN_SANITIZE)" OFF)
if(CARGOTWIN_FUZZ AND NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "CARGOTWIN_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++-14 -DCMAKE_C_COMPILER=clang-14")
endif()

# Release at -O2 (the optimisation the golden hashes were made with; -g does not change the code GCC
# makes) and without debug info, which doubled the compile time of the json-heavy files; configure with
# -DCMAKE_BUILD_TYPE=RelWithDebInfo to debug.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "build type" FORCE)
endif()
if(NOT CARGOTWIN_RELEASE_FLAGS_SET)
  set(CMAKE_CXX_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "flags of the Release build" FORCE)
  set(CMAKE_C_FLAGS_RELEASE "-O2 -DNDEBUG" CACHE STRING "flags of the Release build" FORCE)
  set(CARGOTWIN_RELEASE_FLAGS_SET ON CACHE INTERNAL "")
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
# executables land in build/ itself (build/cargotwin)
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

include(cmake/CargotwinOptions.cmake)

find_package(PkgConfig REQUIRED)
pkg_check_modules(BULLET REQUIRED IMPORTED_TARGET bullet-float64)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)

add_subdirectory(sim)
add_subdirectory(wire)
add_subdirectory(robot)
add_subdirectory(hold)
add_subdirectory(wenv)
add_subdirectory(qaksys)
add_subdirectory(qakenv)
add_subdirectory(render)
add_subdirectory(scenarios)
add_subdirectory(serve)
add_subdirectory(app)
add_subdirectory(bench)

if(CARGOTWIN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
