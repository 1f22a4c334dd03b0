// Vector math and the three cameras: overview (3/4 perspective), top (orthographic plan),
// follow (behind the robot). See detail/camera.hpp for the frames.
#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

#include "render/detail/camera.hpp"

namespace cargotwin::render::detail {

double dot(const Vec3& a, const Vec3& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
Vec3 cross(const Vec3& a, const Vec3& b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double length(const Vec3& a) { return std::sqrt(dot(a, a)); }
Vec3 normalize(const Vec3& a) {
  const double l = length(a);
  return l > 0 ? a * (1.0 / l) : Vec3{0, 0, 1};
}

// plain triple loops: fixed evaluation order, so the same inputs give the same bits
Mat4 Mat4::operator*(const Mat4& o) const {
  Mat4 r;
  for (int c = 0; c < 4; ++c)
    for (int row = 0; row < 4; ++row) {
      double s = 0;
      for (int k = 0; k < 4; ++k) s += at(row, k) * o.at(k, c);
      r.at(row, c) = s;
    }
  return r;
}

std::array<double, 4> Mat4::transform4(const Vec3& p) const {
  std::array<double, 4> r{};
  for (int row = 0; row < 4; ++row) r[row] = at(row, 0) * p.x + at(row, 1) * p.y + at(row, 2) * p.z + at(row, 3);
  return r;
}

Vec3 Mat4::transform_point(const Vec3& p) const {
  const auto r = transform4(p);
  const double w = r[3] != 0 ? r[3] : 1.0;
  return {r[0] / w, r[1] / w, r[2] / w};
}

// the usual unit-quaternion matrix; a zero quaternion (unset pose) gives the identity
Mat4 rotation(const std::array<double, 4>& q) {
  double x = q[0], y = q[1], z = q[2], w = q[3];
  const double n = std::sqrt(x * x + y * y + z * z + w * w);
  if (n <= 0) return {};
  x /= n, y /= n, z /= n, w /= n;
  Mat4 r;
  r.at(0, 0) = 1 - 2 * (y * y + z * z);
  r.at(0, 1) = 2 * (x * y - z * w);
  r.at(0, 2) = 2 * (x * z + y * w);
  r.at(1, 0) = 2 * (x * y + z * w);
  r.at(1, 1) = 1 - 2 * (x * x + z * z);
  r.at(1, 2) = 2 * (y * z - x * w);
  r.at(2, 0) = 2 * (x * z - y * w);
  r.at(2, 1) = 2 * (y * z + x * w);
  r.at(2, 2) = 1 - 2 * (x * x + y * y);
  return r;
}

Mat4 translation(const Vec3& t) {
  Mat4 r;
  r.at(0, 3) = t.x, r.at(1, 3) = t.y, r.at(2, 3) = t.z;
  return r;
}

Mat4 scaling(const Vec3& s) {
  Mat4 r;
  r.at(0, 0) = s.x, r.at(1, 1) = s.y, r.at(2, 2) = s.z;
  return r;
}

// gluLookAt: rows are the camera's right, up and backward axes
Mat4 look_at(const Vec3& eye, const Vec3& target, const Vec3& up) {
  const Vec3 f = normalize(target - eye);
  const Vec3 s = normalize(cross(f, up));
  const Vec3 u = cross(s, f);
  Mat4 r;
  r.at(0, 0) = s.x, r.at(0, 1) = s.y, r.at(0, 2) = s.z, r.at(0, 3) = -dot(s, eye);
  r.at(1, 0) = u.x, r.at(1, 1) = u.y, r.at(1, 2) = u.z, r.at(1, 3) = -dot(u, eye);
  r.at(2, 0) = -f.x, r.at(2, 1) = -f.y, r.at(2, 2) = -f.z, r.at(2, 3) = dot(f, eye);
  return r;
}

// glFrustum / glOrtho: the window (l, r, b, t) at the near plane n, depth range n .. f
Mat4 frustum(double l, double r, double b, double t, double n, double f) {
  Mat4 m;
  m.m.fill(0);
  m.at(0, 0) = 2 * n / (r - l);
  m.at(0, 2) = (r + l) / (r - l);
  m.at(1, 1) = 2 * n / (t - b);
  m.at(1, 2) = (t + b) / (t - b);
  m.at(2, 2) = -(f + n) / (f - n);
  m.at(2, 3) = -2 * f * n / (f - n);
  m.at(3, 2) = -1;
  return m;
}

Mat4 ortho(double l, double r, double b, double t, double n, double f) {
  Mat4 m;
  m.at(0, 0) = 2 / (r - l);
  m.at(0, 3) = -(r + l) / (r - l);
  m.at(1, 1) = 2 / (t - b);
  m.at(1, 3) = -(t + b) / (t - b);
  m.at(2, 2) = -2 / (f - n);
  m.at(2, 3) = -(f + n) / (f - n);
  return m;
}

// swaps y and z: a reflection (determinant -1), which is what un-mirrors the plan
Mat4 hold_to_display() {
  Mat4 p;
  p.m.fill(0);
  p.at(0, 0) = 1;
  p.at(1, 2) = 1;
  p.at(2, 1) = 1;
  p.at(3, 3) = 1;
  return p;
}

std::array<Vec3, 8> Bounds::corners() const {
  std::array<Vec3, 8> c;
  for (int i = 0; i < 8; ++i) c[i] = {(i & 1) ? hi.x : lo.x, (i & 2) ? hi.y : lo.y, (i & 4) ? hi.z : lo.z};
  return c;
}

Bounds scene_bounds(const sim::SceneView& scene) {
  Bounds b{{0, 0, 0}, {std::max(scene.hold_w_m, 0.1), std::max(scene.hold_h_m, 0.1), 0.3}};
  for (const sim::VisualBody& v : scene.bodies) {
    if (v.role != sim::BodyRole::floor && v.role != sim::BodyRole::wall && v.role != sim::BodyRole::led && v.role != sim::BodyRole::sonar) continue;
    // the body's oriented box, grown into the bounds corner by corner
    const Mat4 m = translation({v.pos[0], v.pos[1], v.pos[2]}) * rotation(v.quat);
    for (int i = 0; i < 8; ++i) {
      const Vec3 local{(i & 1) ? v.half[0] : -v.half[0], (i & 2) ? v.half[1] : -v.half[1],
                       (i & 4) ? v.half[2] : -v.half[2]};
      const Vec3 p = m.transform_point(local);
      b.lo = {std::min(b.lo.x, p.x), std::min(b.lo.y, p.y), std::min(b.lo.z, p.z)};
      b.hi = {std::max(b.hi.x, p.x), std::max(b.hi.y, p.y), std::max(b.hi.z, p.z)};
    }
  }
  return b;
}

// the largest scale that fits the bounds into the region, centred in it
PlanTransform top_plan(const sim::SceneView& scene, int /*width*/, int height, int region_w) {
  const Bounds b = scene_bounds(scene);
  const double bw = b.hi.x - b.lo.x, bh = b.hi.y - b.lo.y;
  const double margin = 1.06;  // a little air around the walls
  PlanTransform tf;
  tf.px_per_m = std::min(region_w / bw, height / bh) / margin;
  const Vec3 c = b.centre();
  tf.x0 = region_w * 0.5 - c.x * tf.px_per_m;
  tf.y0 = height * 0.5 - c.y * tf.px_per_m;
  return tf;
}

namespace {

// a perspective camera in the display frame, its window fitted around the given hold points
// (tangent-space bounds of the points seen from the eye, widened to the region's aspect)
Camera fit_perspective(const Vec3& eye_h, const Vec3& target_h, const std::array<Vec3, 8>& pts, int width,
                       int height, int region_w, double far_m) {
  const Mat4 p = hold_to_display();
  const Mat4 view = look_at(p.transform_point(eye_h), p.transform_point(target_h), {0, 1, 0}) * p;
  // tangent-space extent of the points: x / depth and y / depth in the camera frame
  double a0 = std::numeric_limits<double>::max(), a1 = -a0, b0 = a0, b1 = -a0;
  for (const Vec3& q : pts) {
    const Vec3 v = view.transform_point(q);
    const double depth = std::max(0.05, -v.z);
    a0 = std::min(a0, v.x / depth), a1 = std::max(a1, v.x / depth);
    b0 = std::min(b0, v.y / depth), b1 = std::max(b1, v.y / depth);
  }
  // widen the tighter direction to the region's aspect, add 5 % air, and stretch the window to
  // the right over the HUD sidebar so the points sit centred in the free region
  const double aspect = static_cast<double>(region_w) / height;
  double hw = (a1 - a0) * 0.5, hh = (b1 - b0) * 0.5;
  const double cx = (a0 + a1) * 0.5, cy = (b0 + b1) * 0.5;
  if (hw < hh * aspect) hw = hh * aspect;
  else hh = hw / aspect;
  hw *= 1.05, hh *= 1.05;
  const double n = 0.05;
  const double l = (cx - hw) * n, r_region = (cx + hw) * n;
  const double r = l + (r_region - l) * width / region_w;
  Camera cam;
  cam.view_proj = frustum(l, r, (cy - hh) * n, (cy + hh) * n, n, far_m) * view;
  cam.eye = eye_h;
  return cam;
}

}  // namespace

Camera make_camera(const sim::SceneView& scene, CameraView view, int width, int height, int region_w) {
  const Bounds b = scene_bounds(scene);
  const Vec3 c = b.centre();
  const double diag = length(b.hi - b.lo);
  if (view == CameraView::top) {
    // straight down: pixel = x0 + x * s, y0 + y * s; higher z is nearer
    const PlanTransform tf = top_plan(scene, width, height, region_w);
    const double zlo = b.lo.z - 1.0, zhi = b.hi.z + 3.0;
    Camera cam;
    cam.perspective = false;
    Mat4& m = cam.view_proj;
    m.m.fill(0);
    m.at(0, 0) = 2 * tf.px_per_m / width;
    m.at(0, 3) = 2 * tf.x0 / width - 1;
    m.at(1, 1) = -2 * tf.px_per_m / height;
    m.at(1, 3) = 1 - 2 * tf.y0 / height;
    m.at(2, 2) = -2 / (zhi - zlo);
    m.at(2, 3) = 1 + 2 * zlo / (zhi - zlo);
    m.at(3, 3) = 1;
    cam.eye = {c.x, c.y, zhi};
    return cam;
  }
  if (view == CameraView::overview) {
    // from the IOPort side (+y), 52 degrees above the floor, far enough for a 40 degree view
    const double el = 52.0 * std::numbers::pi / 180.0, tan_half = std::tan(20.0 * std::numbers::pi / 180.0);
    const Vec3 back{0, std::cos(el), std::sin(el)};
    const Vec3 target{c.x, c.y, 0.0};
    // the distance at which a symmetric 40 degree view holds every corner; fit_perspective then
    // re-fits the window tightly around them from there
    double dist = 0;
    for (const Vec3& q : b.corners()) {
      const Vec3 d = q - target;
      const double along = dot(d, back);
      const double side = std::max(std::abs(d.x) / (tan_half * region_w / height),
                                   std::abs(d.z * std::cos(el) - d.y * std::sin(el)) / tan_half);
      dist = std::max(dist, along + side);
    }
    const Vec3 eye = target + back * dist;
    return fit_perspective(eye, target, b.corners(), width, height, region_w, dist + 2 * diag + 5);
  }
  if (view == CameraView::follow) {
    // behind and above the robot, looking a little ahead of it
    const Vec3 robot{scene.robot_x, scene.robot_y, 0.0};
    const Vec3 fwd{std::cos(scene.robot_yaw_rad), std::sin(scene.robot_yaw_rad), 0.0};
    // stay inside the hold: with a wall close behind, come nearer and climb instead
    const double margin = 0.08, want = 1.3;
    double back = want;
    if (fwd.x > 1e-9) back = std::min(back, (robot.x - margin) / fwd.x);
    if (fwd.x < -1e-9) back = std::min(back, (robot.x - (scene.hold_w_m - margin)) / fwd.x);
    if (fwd.y > 1e-9) back = std::min(back, (robot.y - margin) / fwd.y);
    if (fwd.y < -1e-9) back = std::min(back, (robot.y - (scene.hold_h_m - margin)) / fwd.y);
    back = std::max(back, 0.0);
    const Vec3 eye = robot - fwd * back + Vec3{0, 0, 1.0 + 0.9 * (want - back)};
    const Vec3 target = robot + fwd * 0.6;
    const Mat4 p = hold_to_display();
    const Mat4 view = look_at(p.transform_point(eye), p.transform_point(target), {0, 1, 0}) * p;
    // a 54 degree vertical view centred in the free region
    const double n = 0.03, hh = std::tan(27.0 * std::numbers::pi / 180.0), hw = hh * region_w / height;
    Camera cam;
    cam.view_proj = frustum(-hw * n, (-hw + 2 * hw * width / region_w) * n, -hh * n, hh * n, n, 2 * diag + 10) * view;
    cam.eye = eye;
    return cam;
  }
  // only a value cast from outside the enum gets here
  throw std::invalid_argument("camera " + std::to_string(static_cast<int>(view)) + " is none of overview, top, follow");
}

}  // namespace cargotwin::render::detail
