# wenv: the WEnv-compatible endpoint (docs/WENV.md). The protocol and the move executor (a wheel-level
# sim::Controller) need no socket; the endpoint's sockets are Boost.Beast (WebSocket, header-only
# from Debian's libboost-dev) and cpp-httplib (HTTP, as serve/).
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)
if(NOT TARGET PkgConfig::HTTPLIB)
  pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET GLOBAL cpp-httplib)
endif()
cargotwin_library(wenv)
target_link_libraries(cargotwin_wenv PUBLIC cargotwin::hold cargotwin::robot cargotwin::sim PRIVATE Boost::headers PkgConfig::HTTPLIB Threads::Threads)
