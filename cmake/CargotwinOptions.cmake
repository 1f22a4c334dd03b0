# per-target flags: warnings on, no contraction of floating-point expressions (determinism), no fast-math.
function(cargotwin_target_options tgt)
  target_compile_options(${tgt} PRIVATE -Wall -Wextra -Wpedantic -ffp-contract=off -fno-fast-math)
  target_compile_features(${tgt} PUBLIC cxx_std_20)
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
