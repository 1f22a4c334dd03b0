# per-target flags: warnings on, no contraction of floating-point expressions (determinism), no fast-math.
# CARGOTWIN_SANITIZE adds ASan + UBSan (any UB aborts the program); CARGOTWIN_FUZZ adds libFuzzer's
# coverage instrumentation, so that the fuzz targets see inside the libraries they call.
function(cargotwin_flags tgt)
  target_compile_options(${tgt} PRIVATE -Wall -Wextra -Wpedantic -ffp-contract=off -fno-fast-math)
  target_compile_features(${tgt} PUBLIC cxx_std_20)
  if(CARGOTWIN_SANITIZE OR CARGOTWIN_FUZZ)
    target_compile_options(${tgt} PRIVATE -fsanitize=address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
    target_link_options(${tgt} PUBLIC -fsanitize=address,undefined)
  endif()
  if(CARGOTWIN_FUZZ)
    target_compile_options(${tgt} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
endfunction()

# Precompiled headers: nlohmann/json reaches almost every file (through sim/controller.hpp, hold/layout.hpp,
# scenarios/scenario.hpp) and Catch2's single header every test; parsing them was ~2 s of each file's
# compile. Donor targets precompile them once and every target reuses an artifact made with its own
# flags: libraries are compiled -fPIC, executables -fPIE (a PCH made with the other is refused), so
# there is one donor of each kind (and the tests' one with Catch2, an executable too).
option(CARGOTWIN_PCH "precompile nlohmann/json (and Catch2 for the tests) once for every target" ON)
set(CARGOTWIN_PCH_HEADERS <nlohmann/json.hpp> <string> <vector> <map> <optional> <functional>)
if(CARGOTWIN_PCH)
  add_library(cargotwin_pch OBJECT ${PROJECT_SOURCE_DIR}/cmake/pch.cpp)
  add_executable(cargotwin_pch_exe ${PROJECT_SOURCE_DIR}/cmake/pch.cpp)
  foreach(d cargotwin_pch cargotwin_pch_exe)
    cargotwin_flags(${d})
    target_precompile_headers(${d} PRIVATE ${CARGOTWIN_PCH_HEADERS})
  endforeach()
endif()

function(cargotwin_target_options tgt)
  cargotwin_flags(${tgt})
  # (the fuzz targets compile with -fsanitize=fuzzer, which clang refuses to mix with a PCH made without it)
  if(CARGOTWIN_PCH AND NOT tgt MATCHES "^fuzz_")
    get_target_property(type ${tgt} TYPE)
    if(tgt MATCHES "^test_" AND TARGET cargotwin_test_pch)
      target_precompile_headers(${tgt} REUSE_FROM cargotwin_test_pch)
    elseif(type STREQUAL "MODULE_LIBRARY" OR type STREQUAL "SHARED_LIBRARY")
      # plug-ins hide their symbols (-fvisibility=hidden), which clang refuses to mix with a PCH made without
    elseif(type STREQUAL "EXECUTABLE")
      target_precompile_headers(${tgt} REUSE_FROM cargotwin_pch_exe)
    else()
      target_precompile_headers(${tgt} REUSE_FROM cargotwin_pch)
    endif()
  endif()
endfunction()

# cargotwin_library(name) : a static library of the folder's *.cpp (but main.cpp), alias cargotwin::name
function(cargotwin_library name)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  list(FILTER srcs EXCLUDE REGEX "/main\\.cpp$")
  add_library(cargotwin_${name} STATIC ${srcs} ${CMAKE_CURRENT_SOURCE_DIR}/CMakeLists.txt)
  set_target_properties(cargotwin_${name} PROPERTIES LINKER_LANGUAGE CXX)
  add_library(cargotwin::${name} ALIAS cargotwin_${name})
  target_include_directories(cargotwin_${name} PUBLIC ${PROJECT_SOURCE_DIR})
  cargotwin_target_options(cargotwin_${name})
endfunction()
