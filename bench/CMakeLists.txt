# benchmarks: built with everything else (CI builds them), never run by ctest; bench/run.sh runs them
file(GLOB bench_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src ${bench_srcs})
  get_filename_component(n ${src} NAME_WE)
  add_executable(${n} ${src})
  target_link_libraries(${n} PRIVATE cargotwin::hold)
  # render_bench draws scenes and runs scenarios with pictures; twin_bench runs the whole twin
  if(n STREQUAL "render_bench" OR n STREQUAL "twin_bench")
    target_link_libraries(${n} PRIVATE cargotwin::render cargotwin::scenarios)
  endif()
  cargotwin_target_options(${n})
endforeach()

# the peer engine for twin_bench: MuJoCo (Debian's libmujoco-dev, installed by scripts/setup.sh).
# Found by header and library: Debian's mujocoConfig.cmake names an include folder it does not ship.
find_path(CARGOTWIN_MUJOCO_INCLUDE mujoco/mujoco.h)
find_library(CARGOTWIN_MUJOCO_LIB mujoco)
if(CARGOTWIN_MUJOCO_INCLUDE AND CARGOTWIN_MUJOCO_LIB)
  target_include_directories(twin_bench SYSTEM PRIVATE ${CARGOTWIN_MUJOCO_INCLUDE})
  target_link_libraries(twin_bench PRIVATE ${CARGOTWIN_MUJOCO_LIB})
  target_compile_definitions(twin_bench PRIVATE CARGOTWIN_HAVE_MUJOCO=1)
else()
  message(STATUS "cargotwin: MuJoCo not found: twin_bench is built without its peer comparison")
endif()
