#pragma once
// Off-screen rendering of a sim::SceneView into an RGB image.
//
// Backends: OSMesa (software OpenGL, Mesa llvmpipe; built when CARGOTWIN_WITH_RENDER is ON) and a
// null backend (a blank image, available() == false) used when OpenGL is not built in, when
// libOSMesa cannot be loaded or the OSMesa context cannot be made, or on request (Backend::null).
// libOSMesa is not linked: it is loaded (dlopen, with Mesa's libLLVM) when the first OSMesa
// renderer is created, and stays loaded; a process that never creates one never loads it.
// Environment: CARGOTWIN_OSMESA_LIB, when set and not empty, is the library loaded instead of
// libOSMesa.so.8 (a file name searched as dlopen searches, or a path); read at each creation. The
// first library loaded stays the one used: naming a different one afterwards makes the OSMesa
// backend fail to start (the null backend for Backend::automatic) with the reason.
//
// Frames: the scene's hold frame (x right, y down, z up, metres) is shown as the plan reads: row 0
// at the back (top of the top view), column 0 on the left; pictures are never mirrored.
// Cameras: overview (3/4 perspective from the IOPort side, the whole hold), top (orthographic
// plan, the whole hold; pixel mapping given by plan_transform), follow (behind and above the
// robot, from SceneView::robot_x/robot_y/robot_yaw_rad).
// Roles the renderer looks at (VisualBody::role, sim::BodyRole): floor (gets the cell grid, drawn
// from SceneView::cell_m/cols/rows, and shadows), floor, wall, led, sonar (frame the cameras:
// moving bodies never move the view), home, ioport and any body whose top is below 1 cm (floor
// markings: they receive shadows, cast none), wheel (stripes and spokes, so its turning shows).
// HOME is drawn only if the scene has a "home" marking (a thin box, label "HOME"). A label is
// written on the body's most upward face, reading left to right seen from the IOPort side.
// Emissive bodies are unlit and get a glow; beams are thin emissive rods with a dot at the end.
// Determinism: the same SceneView and options give the same bytes (tested) with the same Mesa;
// llvmpipe's output does not depend on LP_NUM_THREADS (checked with 0..8 threads).
// Threads: a Renderer may be used from one thread at a time; separate Renderers are independent.
#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include "render/image.hpp"
#include "sim/scene.hpp"

namespace cargotwin::render {

// The cameras (above), spelled overview, top, follow where a user names one (--camera).
enum class CameraView { overview, top, follow };
const char* to_string(CameraView c);
std::optional<CameraView> camera_from(std::string_view name);
// the camera named, or std::invalid_argument "unknown camera 'NAME': use overview, top or follow"
CameraView parse_camera(const std::string& name);

// The backends: automatic (OSMesa when built and working, else null), osmesa, null.
enum class Backend { automatic, osmesa, null };
const char* to_string(Backend b);  // auto, osmesa, null

struct RenderOptions {
  int width = 1280, height = 720;   // px
  CameraView camera = CameraView::overview;
  bool hud = true;                  // the HUD sidebar (time, load, slots, LED, sonar, task, messages)
  // multisample anti-aliasing: 1 (off), 2 or 4. Smooth edges cost 3-4x the frame time in
  // llvmpipe (2 and 4 cost the same): worth it for stills and short clips, not for long videos.
  int samples = 1;
  bool shadows = true;              // soft cast shadows of the bodies on the floor
  // draw again only the regions of the picture that changed since this renderer's last frame (the
  // rest is kept): the same pixels as drawing it whole (tested), a fraction of the work when little
  // moves. false: every frame drawn whole (for comparison; a frame whose drawing is exactly the
  // last one's is still not drawn again). Anti-aliased frames are always drawn whole.
  bool incremental = true;
  Backend backend = Backend::automatic;
};

class Renderer {
 public:
  struct Impl;  // a backend
  ~Renderer();
  Renderer(const Renderer&) = delete;
  Renderer& operator=(const Renderer&) = delete;

  // the OSMesa backend, or the null backend when OSMesa is not built in, libOSMesa cannot be
  // loaded or it fails to start (why_not() says why, e.g. "OpenGL: cannot load libOSMesa.so.8:
  // <dlerror()>"). Throws std::invalid_argument for bad options (size outside 16..8192, samples
  // not 1/2/4), or for backend osmesa when it cannot start.
  static std::unique_ptr<Renderer> create(const RenderOptions& opts = {});
  static std::unique_ptr<Renderer> create_null(const RenderOptions& opts = {});
  // loads the backend's library (libOSMesa and LLVM: ~0.05 s of relocations) without starting a
  // context, so no thread is made: a process forked afterwards finds it loaded. false when it
  // cannot be loaded (create() then says why); true for the null backend
  static bool preload(Backend backend = Backend::automatic);

  // RGB8, width * height * 3, top row first. The null backend returns a black image.
  Image render(const sim::SceneView& scene);
  // the same with another camera than the options'
  Image render(const sim::SceneView& scene, CameraView camera);
  // the same into an image whose storage is reused when it has the size (a video's frames: no
  // fresh megabytes to fault in per frame)
  void render(const sim::SceneView& scene, Image& into);

  bool available() const;      // false for the null backend
  std::string info() const;    // e.g. "OSMesa: llvmpipe (LLVM 15.0.6, 256 bits), GL 4.5 ..."
  std::string why_not() const; // why the null backend was chosen ("" otherwise)
  const RenderOptions& options() const;

 private:
  explicit Renderer(std::unique_ptr<Impl> impl);
  void render_into(const sim::SceneView& scene, CameraView camera, Image& into);
  std::unique_ptr<Impl> impl_;
};

// where hold-frame points land in a "top" camera image made with these options (the HUD sidebar,
// when on, narrows the area the plan is fitted into)
PlanTransform plan_transform(const sim::SceneView& scene, const RenderOptions& opts);

// the HUD drawn into an image already rendered (used by the OSMesa backend; usable on any image)
void draw_hud(Image& img, const sim::Hud& hud);
// the part of the image width the HUD sidebar covers (the scene is fitted into the rest), px
int hud_sidebar_width(int width, int height);

}  // namespace cargotwin::render
