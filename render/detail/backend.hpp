#pragma once
// Private to render/: the backend interface behind Renderer, and the OSMesa factory.
#include <memory>
#include <string>

#include "render/renderer.hpp"

namespace cargotwin::render {

struct Renderer::Impl {
  virtual ~Impl() = default;
  // the scene only (no HUD) into `out`, width x height RGB8, top row first (out's storage reused
  // when it has the size); camera already validated
  virtual void render(const sim::SceneView& scene, CameraView camera, Image& out) = 0;
  virtual bool available() const = 0;
  virtual std::string info() const = 0;
  RenderOptions opts;
  std::string why_not;
};

namespace detail {
// the left part of the image the scene is fitted into (the HUD sidebar covers the rest), px
int scene_region_width(const RenderOptions& opts);
// an OSMesa backend, or nullptr with the reason in *why (no OpenGL built in, libOSMesa not
// loadable, context failure, ...)
std::unique_ptr<Renderer::Impl> make_osmesa(const RenderOptions& opts, std::string* why);
// loads libOSMesa (render/gl_api.cpp); false without OpenGL built in
bool preload_osmesa();
}  // namespace detail

}  // namespace cargotwin::render
