// The OSMesa backend's GL entry points, loaded with dlopen/dlsym on first use (see
// render/detail/gl_api.hpp). Compiled only when CARGOTWIN_WITH_RENDER is ON.
#include "render/detail/gl_api.hpp"

#include <dlfcn.h>

#include <cstdlib>
#include <mutex>
#include <vector>

namespace cargotwin::render::detail {

GlApi gl_api;

namespace {

constexpr const char* kEnvLib = "CARGOTWIN_OSMESA_LIB";
// the soname the package gives (libosmesa6), then the development link
constexpr const char* kDefaultLibs[] = {"libOSMesa.so.8", "libOSMesa.so"};

std::mutex g_mu;          // guards what follows and the one write of gl_api
void* g_handle = nullptr; // the library gl_api came from; null before the first success
std::string g_request;    // what was asked for then: $CARGOTWIN_OSMESA_LIB, "" for the default

std::string dl_error() {
  const char* e = dlerror();
  return e ? e : "unknown dlerror";
}

template <class Fn>
bool bind_symbol(void* h, const char* name, Fn& slot, const std::string& lib, std::string* why) {
  dlerror();  // clear: a null from dlsym is an error only if dlerror() then says so
  void* p = dlsym(h, name);
  if (!p) {
    if (why) *why = "OpenGL: " + lib + " has no " + name + ": " + dl_error();
    return false;
  }
  slot = reinterpret_cast<Fn>(p);  // POSIX: dlsym's object pointer converts to a function pointer
  return true;
}

}  // namespace

bool load_gl(std::string* why) {
  const char* env = std::getenv(kEnvLib);
  const std::string request = (env && *env) ? env : "";
  std::lock_guard lock(g_mu);
  if (g_handle && request == g_request) return true;

  std::vector<std::string> names;
  if (request.empty()) names.assign(std::begin(kDefaultLibs), std::end(kDefaultLibs));
  else names.push_back(request);
  void* h = nullptr;
  std::string lib, first_error;
  for (const std::string& n : names) {
    dlerror();
    // RTLD_LOCAL: Mesa's and LLVM's symbols stay out of the global namespace, as linked they were
    // not needed there either (every use goes through the table)
    h = dlopen(n.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (h) {
      lib = n;
      break;
    }
    if (first_error.empty()) first_error = dl_error();
  }
  if (!h) {
    if (why) {
      *why = "OpenGL: cannot load " + names.front();
      if (names.size() > 1) *why += " (nor " + names.back() + ")";
      *why += ": " + first_error;
    }
    return false;
  }
  // never dlclose a library that may hold Mesa and LLVM (their unloading is not safe); a failed
  // one stays mapped, unused
  if (g_handle) {
    if (h == g_handle) {  // the same library by another name: keep the one reference held
      dlclose(h);
      g_request = request;
      return true;
    }
    if (why) *why = "OpenGL: " + lib + " cannot replace the OSMesa library already in use in this process";
    return false;
  }
  GlApi api;
  bool ok = true;
#define CARGOTWIN_GL_BIND(name) ok = ok && bind_symbol(h, #name, api.name, lib, why);
  CARGOTWIN_GL_FUNCTIONS(CARGOTWIN_GL_BIND)
#undef CARGOTWIN_GL_BIND
  if (!ok) return false;
  gl_api = api;
  g_handle = h;
  g_request = request;
  return true;
}

}  // namespace cargotwin::render::detail
