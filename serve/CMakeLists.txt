# serve: `cargotwin serve`, the live web view. The twin in scaled real time (live_twin), the HTTP
# interface apart from any library (api: routing and validation, tested without a socket), the
# server on Debian's cpp-httplib (server), and the page, compiled into the binary (page/).
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
find_package(Threads REQUIRED)

# the page's files become string literals of page_files.cpp: only these are ever served
set(page_specs "index.html|/|text/html" "app.js|/app.js|text/javascript" "style.css|/style.css|text/css"
    "whatif.js|/whatif.js|text/javascript")
set(CARGOTWIN_PAGE_ENTRIES "")
foreach(spec ${page_specs})
  string(REPLACE "|" ";" parts "${spec}")
  list(GET parts 0 file)
  list(GET parts 1 route)
  list(GET parts 2 type)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/page/${file})
  file(READ ${CMAKE_CURRENT_SOURCE_DIR}/page/${file} text)
  string(FIND "${text}" ")cargotwin_page" clash)
  if(NOT clash EQUAL -1)
    message(FATAL_ERROR "serve/page/${file} contains the raw-string delimiter )cargotwin_page")
  endif()
  string(APPEND CARGOTWIN_PAGE_ENTRIES "      {\"${route}\", \"${type}; charset=utf-8\", R\"cargotwin_page(${text})cargotwin_page\"},\n")
endforeach()
configure_file(page_files.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/page_files.cpp @ONLY)

cargotwin_library(serve)
target_sources(cargotwin_serve PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/page_files.cpp)
target_link_libraries(cargotwin_serve PUBLIC cargotwin::scenarios PRIVATE PkgConfig::HTTPLIB Threads::Threads)
