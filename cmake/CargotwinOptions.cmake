# per-target flags: warnings on, no contraction of floating-point expressions (determinism), no fast-math.
# CARGOTWIN_SANITIZE adds ASan + UBSan (any UB aborts the program); CARGOTWIN_FUZZ adds libFuzzer's
# coverage instrumentation, so that the fuzz targets see inside the libraries they call.
function(cargotwin_target_options tgt)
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
