#pragma once
// Private to render/: small vector/matrix math and the cameras' framing of a SceneView.
//
// Frames: the hold frame (x right, y down, z up) reads like the plan; shown as-is with a
// right-handed camera it would be mirrored. Cameras therefore work in a "display" frame
// D = (x, z, y) (x right, y up, z toward the IOPort side) -- a reflection of the hold frame --
// and every matrix handed to OpenGL maps hold-frame points straight to clip space.
#include <array>
#include <string>

#include "render/image.hpp"
#include "render/renderer.hpp"
#include "sim/scene.hpp"

namespace cargotwin::render::detail {

struct Vec3 {
  double x = 0, y = 0, z = 0;
  Vec3 operator+(const Vec3& o) const { return {x + o.x, y + o.y, z + o.z}; }
  Vec3 operator-(const Vec3& o) const { return {x - o.x, y - o.y, z - o.z}; }
  Vec3 operator*(double s) const { return {x * s, y * s, z * s}; }
};
double dot(const Vec3& a, const Vec3& b);
Vec3 cross(const Vec3& a, const Vec3& b);
Vec3 normalize(const Vec3& a);
double length(const Vec3& a);

// 4x4, column-major like OpenGL: m[col * 4 + row]
struct Mat4 {
  std::array<double, 16> m{1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1};
  double& at(int row, int col) { return m[col * 4 + row]; }
  double at(int row, int col) const { return m[col * 4 + row]; }
  Mat4 operator*(const Mat4& o) const;
  Vec3 transform_point(const Vec3& p) const;  // with the perspective divide
  std::array<double, 4> transform4(const Vec3& p) const;  // clip coordinates, w = 1 input
};

// rotation matrix of a quaternion (x, y, z, w; normalised here)
Mat4 rotation(const std::array<double, 4>& q);
Mat4 translation(const Vec3& t);
Mat4 scaling(const Vec3& s);
// right-handed camera view; eye, target and up in the same frame
Mat4 look_at(const Vec3& eye, const Vec3& target, const Vec3& up);
Mat4 frustum(double l, double r, double b, double t, double n, double f);
Mat4 ortho(double l, double r, double b, double t, double n, double f);
// hold -> display frame (x, y, z) -> (x, z, y)
Mat4 hold_to_display();

// an axis-aligned box in the hold frame
struct Bounds {
  Vec3 lo, hi;
  Vec3 centre() const { return (lo + hi) * 0.5; }
  std::array<Vec3, 8> corners() const;
};
// the static frame of the picture: the hold rectangle, the floor, the walls, LED and sonar (moving bodies
// are left out, so the camera stays put from frame to frame)
Bounds scene_bounds(const sim::SceneView& scene);

struct Camera {
  Mat4 view_proj;  // hold frame -> clip space
  Vec3 eye;        // hold frame, m
  bool perspective = true;
};
// the named camera for a width x height image whose left `region_w` pixels are the scene area
// (the rest is under the HUD sidebar)
Camera make_camera(const sim::SceneView& scene, CameraView view, int width, int height, int region_w);
PlanTransform top_plan(const sim::SceneView& scene, int width, int height, int region_w);

}  // namespace cargotwin::render::detail
