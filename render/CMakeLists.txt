# render: off-screen drawing of a sim::SceneView (OSMesa), PNG, contact sheets, plots, video via ffmpeg.
# depends on sim/ (header-only scene types) and nothing else of the project.
cargotwin_library(render)
target_link_libraries(cargotwin_render PUBLIC cargotwin::sim)

# stb (PNG writer, TrueType rasteriser) is needed in both modes: images and text need no OpenGL.
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
target_link_libraries(cargotwin_render PRIVATE PkgConfig::STB)

if(CARGOTWIN_WITH_RENDER)
  # libOSMesa exports the whole GL API itself: link it alone, never libGL (glvnd would dispatch
  # to a GLX vendor instead of OSMesa).
  pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
  target_link_libraries(cargotwin_render PRIVATE PkgConfig::OSMESA)
  target_compile_definitions(cargotwin_render PRIVATE CARGOTWIN_WITH_RENDER=1)
else()
  # null backend only: the OSMesa translation unit is not compiled
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/osmesa_renderer.cpp PROPERTIES HEADER_FILE_ONLY TRUE)
  target_compile_definitions(cargotwin_render PRIVATE CARGOTWIN_WITH_RENDER=0)
endif()
