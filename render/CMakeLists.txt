# render: off-screen drawing of a sim::SceneView (OSMesa), PNG, contact sheets, plots, video via ffmpeg.
# depends on sim/ (header-only scene types) and nothing else of the project.
cargotwin_library(render)
target_link_libraries(cargotwin_render PUBLIC cargotwin::sim)

# stb (PNG writer, TrueType rasteriser) is needed in both modes: images and text need no OpenGL.
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
target_link_libraries(cargotwin_render PRIVATE PkgConfig::STB)
# PNG files through libpng (zlib's fastest level: several times faster than stb's writer)
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng)
target_link_libraries(cargotwin_render PRIVATE PkgConfig::PNG)

if(CARGOTWIN_WITH_RENDER)
  # libOSMesa is not linked: gl_api.cpp dlopens libOSMesa.so.8 when the first OSMesa renderer is
  # made, so that processes which never render do not load it and libLLVM at start-up (most of
  # their start-up time). The package is still required for its headers and compile flags, and at
  # run time (else "auto" falls back to the null backend). libOSMesa exports the whole GL API
  # itself: it is the only library looked in, never libGL (glvnd would dispatch to a GLX vendor).
  pkg_check_modules(OSMESA REQUIRED osmesa)
  target_include_directories(cargotwin_render SYSTEM PRIVATE ${OSMESA_INCLUDE_DIRS})
  target_compile_options(cargotwin_render PRIVATE ${OSMESA_CFLAGS_OTHER})
  target_link_libraries(cargotwin_render PRIVATE ${CMAKE_DL_LIBS})
  target_compile_definitions(cargotwin_render PRIVATE CARGOTWIN_WITH_RENDER=1)
else()
  # null backend only: the OSMesa translation units are not compiled
  set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/osmesa_renderer.cpp ${CMAKE_CURRENT_SOURCE_DIR}/gl_api.cpp
                              PROPERTIES HEADER_FILE_ONLY TRUE)
  target_compile_definitions(cargotwin_render PRIVATE CARGOTWIN_WITH_RENDER=0)
endif()

# the in-process video encoder (render/detail/libav_encoder.hpp): libavcodec and libavformat's
# headers for their declarations; the libraries are loaded with dlopen on first use, never linked.
# Without the headers VideoWriter has the ffmpeg program only.
pkg_check_modules(LIBAV IMPORTED_TARGET libavcodec libavformat libavutil)
if(LIBAV_FOUND)
  target_include_directories(cargotwin_render SYSTEM PRIVATE ${LIBAV_INCLUDE_DIRS})
  target_link_libraries(cargotwin_render PRIVATE ${CMAKE_DL_LIBS})
  target_compile_definitions(cargotwin_render PRIVATE CARGOTWIN_WITH_LIBAV=1)
else()
  message(STATUS "cargotwin: libavcodec/libavformat headers not found: video through the ffmpeg program only")
  target_compile_definitions(cargotwin_render PRIVATE CARGOTWIN_WITH_LIBAV=0)
endif()
