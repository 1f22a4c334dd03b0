// Renderer: option checks, backend choice (OSMesa or null), the HUD pass, plan_transform.
#include "render/renderer.hpp"

#include <stdexcept>

#include "render/detail/backend.hpp"
#include "render/detail/camera.hpp"

namespace cargotwin::render {
namespace {

// the backend that draws nothing: a black image of the requested size
struct NullRenderer final : Renderer::Impl {
  void render(const sim::SceneView&, CameraView, Image& out) override {
    out.width = opts.width;
    out.height = opts.height;
    out.rgb.assign(static_cast<size_t>(opts.width) * opts.height * 3, 0);
  }
  bool available() const override { return false; }
  std::string info() const override { return "null renderer (no OpenGL)"; }
};

void check_options(const RenderOptions& o) {
  if (o.width < 16 || o.height < 16 || o.width > 8192 || o.height > 8192)
    throw std::invalid_argument("render size " + std::to_string(o.width) + "x" + std::to_string(o.height) +
                                " is out of range: width and height must be 16..8192");
  if (o.samples != 1 && o.samples != 2 && o.samples != 4)
    throw std::invalid_argument("samples = " + std::to_string(o.samples) + ": use 1 (no anti-aliasing), 2 or 4");
}

}  // namespace

const char* to_string(CameraView c) {
  switch (c) {
    case CameraView::overview: return "overview";
    case CameraView::top: return "top";
    case CameraView::follow: return "follow";
  }
  return "overview";
}

std::optional<CameraView> camera_from(std::string_view name) {
  for (CameraView c : {CameraView::overview, CameraView::top, CameraView::follow})
    if (name == to_string(c)) return c;
  return std::nullopt;
}

CameraView parse_camera(const std::string& name) {
  if (const auto c = camera_from(name)) return *c;
  throw std::invalid_argument("unknown camera '" + name + "': use overview, top or follow");
}

const char* to_string(Backend b) {
  switch (b) {
    case Backend::automatic: return "auto";
    case Backend::osmesa: return "osmesa";
    case Backend::null: return "null";
  }
  return "auto";
}

Renderer::Renderer(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Renderer::~Renderer() = default;

// bad options are the caller's mistake (thrown); a missing or broken OpenGL is the machine's
// (the null backend, with the reason in why_not(), unless OSMesa was asked for by name)
std::unique_ptr<Renderer> Renderer::create(const RenderOptions& opts) {
  check_options(opts);
  std::string why;
  std::unique_ptr<Impl> impl;
  if (opts.backend != Backend::null) impl = detail::make_osmesa(opts, &why);
  if (!impl && opts.backend == Backend::osmesa) throw std::invalid_argument("the OSMesa renderer cannot start: " + why);
  if (!impl) {
    impl = std::make_unique<NullRenderer>();
    impl->why_not = opts.backend == Backend::null ? "null backend requested" : why;
  }
  impl->opts = opts;
  return std::unique_ptr<Renderer>(new Renderer(std::move(impl)));
}

bool Renderer::preload(Backend backend) { return backend == Backend::null || detail::preload_osmesa(); }

std::unique_ptr<Renderer> Renderer::create_null(const RenderOptions& opts) {
  RenderOptions o = opts;
  o.backend = Backend::null;
  return create(o);
}

Image Renderer::render(const sim::SceneView& scene) { return render(scene, impl_->opts.camera); }

void Renderer::render(const sim::SceneView& scene, Image& into) { render_into(scene, impl_->opts.camera, into); }

Image Renderer::render(const sim::SceneView& scene, CameraView camera) {
  Image img;
  render_into(scene, camera, img);
  return img;
}

void Renderer::render_into(const sim::SceneView& scene, CameraView camera, Image& into) {
  // the backend draws the scene; the HUD goes on top on the CPU (not on the null backend's blank)
  impl_->render(scene, camera, into);
  if (impl_->available() && impl_->opts.hud) draw_hud(into, scene.hud);
}

bool Renderer::available() const { return impl_->available(); }
std::string Renderer::info() const { return impl_->info(); }
std::string Renderer::why_not() const { return impl_->why_not; }
const RenderOptions& Renderer::options() const { return impl_->opts; }

int detail::scene_region_width(const RenderOptions& o) {
  return o.hud ? o.width - hud_sidebar_width(o.width, o.height) : o.width;
}

PlanTransform plan_transform(const sim::SceneView& scene, const RenderOptions& opts) {
  return detail::top_plan(scene, opts.width, opts.height, detail::scene_region_width(opts));
}

#if !CARGOTWIN_WITH_RENDER
std::unique_ptr<Renderer::Impl> detail::make_osmesa(const RenderOptions&, std::string* why) {
  if (why) *why = "built without OpenGL (CARGOTWIN_WITH_RENDER=OFF)";
  return nullptr;
}
bool detail::preload_osmesa() { return false; }
#endif

}  // namespace cargotwin::render
