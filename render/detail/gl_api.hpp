#pragma once
// Private to render/ (the OSMesa backend): the OSMesa and OpenGL functions it calls, found at run
// time in libOSMesa.so.8 (dlopen) instead of linked. Linking libOSMesa made every process load it
// and libLLVM at start-up (~430k relocations and LLVM's static initialisers, most of the start-up
// time of `cargotwin --help` or a headless run); now only a process that creates an OSMesa
// renderer pays for it, once.
//
// The GL headers are included for the declarations only: every function named in
// CARGOTWIN_GL_FUNCTIONS gets a same-named callable in namespace cargotwin::render that calls
// through the loaded table, so the backend's unqualified calls (glClear(...)) land there and the
// real ::gl* symbols are never referenced. A GL function used by the backend but missing from the
// list would refer to ::glFoo, which no longer links: the build says so (undefined reference).
#define GL_GLEXT_PROTOTYPES 1
#include <GL/osmesa.h>
#include <GL/gl.h>
#include <GL/glext.h>

#include <string>

// every OSMesa / GL function the backend calls, X(name)
#define CARGOTWIN_GL_FUNCTIONS(X)                                                                          \
  X(OSMesaCreateContextAttribs) X(OSMesaDestroyContext) X(OSMesaMakeCurrent)                               \
  X(glAttachShader) X(glBindBuffer) X(glBindFramebuffer) X(glBindRenderbuffer) X(glBindTexture)            \
  X(glBindVertexArray) X(glBlendEquation) X(glBlendFunc) X(glBlendFuncSeparate) X(glBlitFramebuffer)       \
  X(glBufferData) X(glBufferSubData) X(glCheckFramebufferStatus) X(glClear) X(glClearColor) X(glClearStencil) X(glColorMask)  \
  X(glCompileShader) X(glCreateProgram) X(glCreateShader) X(glDeleteBuffers) X(glDeleteFramebuffers)       \
  X(glDeleteProgram) X(glDeleteRenderbuffers) X(glDeleteShader) X(glDeleteTextures)                        \
  X(glDeleteVertexArrays) X(glDepthFunc) X(glDepthMask) X(glDisable) X(glDrawArrays) X(glEnable)           \
  X(glEnableVertexAttribArray) X(glFramebufferRenderbuffer) X(glGenBuffers) X(glGenFramebuffers)           \
  X(glGenRenderbuffers) X(glGenTextures) X(glGenVertexArrays) X(glGenerateMipmap) X(glGetError)            \
  X(glGetIntegerv) X(glGetProgramInfoLog) X(glGetProgramiv) X(glGetShaderInfoLog) X(glGetShaderiv)         \
  X(glGetString) X(glGetUniformLocation) X(glLineWidth) X(glLinkProgram) X(glPixelStorei)                  \
  X(glPolygonOffset) X(glReadPixels) X(glRenderbufferStorageMultisample) X(glScissor) X(glShaderSource)    \
  X(glStencilFunc) X(glStencilMask) X(glStencilOp) X(glTexImage2D) X(glTexParameteri) X(glUniform1f)       \
  X(glUniform1i) X(glUniform3f) X(glUniform4f) X(glUniformMatrix3fv) X(glUniformMatrix4fv) X(glUseProgram) \
  X(glVertexAttribPointer) X(glViewport)

namespace cargotwin::render {
namespace detail {

// one pointer per function, typed from the headers' declarations
struct GlApi {
#define CARGOTWIN_GL_SLOT(name) decltype(&::name) name = nullptr;
  CARGOTWIN_GL_FUNCTIONS(CARGOTWIN_GL_SLOT)
#undef CARGOTWIN_GL_SLOT
};

// the table the callables below use: all null until load_gl() has succeeded, then fixed
extern GlApi gl_api;

// the library named by $CARGOTWIN_OSMESA_LIB if set and not empty, else "libOSMesa.so.8"
// (else "libOSMesa.so"): true when it is loaded with every function of the list. The first
// success fills gl_api and the library stays loaded for the life of the process; a failure is not
// remembered (the next call tries again). On failure *why says which library or symbol is
// missing, e.g. "OpenGL: cannot load libOSMesa.so.8: <dlerror()>". Thread-safe.
bool load_gl(std::string* why);

// a callable with the exact signature of the GL function it stands for (so arguments convert as
// in a direct call). An object rather than a function: unqualified lookup finding a variable turns
// off argument-dependent lookup, which would otherwise also find ::OSMesaMakeCurrent through its
// OSMesaContext argument (a pointer to a struct of the global namespace) and prefer it.
template <class Fn>
struct GlCall;
template <class R, class... A>
struct GlCall<R (*)(A...)> {
  R (*GlApi::*slot)(A...);
  R operator()(A... a) const { return (gl_api.*slot)(a...); }
};

}  // namespace detail

#define CARGOTWIN_GL_CALL(name) inline constexpr detail::GlCall<decltype(&::name)> name{&detail::GlApi::name};
CARGOTWIN_GL_FUNCTIONS(CARGOTWIN_GL_CALL)
#undef CARGOTWIN_GL_CALL

}  // namespace cargotwin::render
