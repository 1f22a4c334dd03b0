// The OSMesa backend: OpenGL 3.3 (compatibility profile, GLSL 330) in Mesa's software rasteriser
// (llvmpipe), no display needed. One frame, into a multisampled target when samples > 1:
//   1. opaque bodies near to far with the floor last (hidden fragments fail the early depth
//      test), lit per vertex (faces are flat: exact for boxes, smooth enough for wheels and
//      spheres); the stencil marks where the floor (2) or a floor marking (1) shows;
//   2. label decals (text textures from stb_truetype) on the bodies' upward faces;
//   3. the cell grid as anti-aliased lines darkening the floor pixels (multiplicative blend);
//   4. soft shadows: per caster the convex hull of its outline flattened along the key light,
//      with a fringe whose width grows with the height that cast it (a penumbra), gathered as
//      "max" in the alpha channel over floor pixels, then one pass darkening them by it;
//   5. translucent bodies (LED glow, beams with alpha) far to near; then resolve and read back.
// Per-pixel work is kept minimal on purpose: llvmpipe pays for every fragment instruction and
// every triangle; a shadow-map lookup per floor pixel cost more than all of the above together.
//
// Static geometry (unit cube, cylinders with stripes and spokes, spheres, a label quad, a glow
// disc) lives in one VBO made at start-up; a body is one draw call with its own model matrix.
//
// libOSMesa is not linked: its functions are called through render/detail/gl_api.hpp, which
// loads the library when the first OSMesa renderer is made (processes that never render never
// load Mesa and LLVM).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <array>
#include <map>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "render/detail/backend.hpp"
#include "render/detail/camera.hpp"
#include "render/detail/gl_api.hpp"
#include "render/detail/text_raster.hpp"

namespace cargotwin::render {
namespace {

using detail::Mat4;
using detail::Vec3;

// --- shaders -------------------------------------------------------------------------------------
// One source, compiled in variants by feature flags rather than switched by uniforms.
enum Feature : int { kLabel = 1, kEmissive = 2, kFade = 4 };  // kFade: colour, alpha x vertex weight

const char* kSceneVs = R"(
layout(location = 0) in vec3 a_pos;
layout(location = 1) in vec3 a_nrm;
layout(location = 2) in vec3 a_uvm;   // texture u, v, and a mark weight (stripes, spokes)
uniform mat4 u_model;       // local -> hold frame
uniform mat3 u_nmat;        // normals, local -> hold frame
uniform mat4 u_view_proj;   // hold frame -> clip
uniform vec4 u_color;
uniform float u_mark;       // how strongly the mesh's marks show
uniform vec3 u_key_dir;     // toward the key light (hold frame, unit)
uniform vec3 u_fill_dir;    // toward the fill light
out vec4 v_color;
#if LABEL
out vec2 v_uv;
#endif
void main() {
  gl_Position = u_view_proj * (u_model * vec4(a_pos, 1.0));
#if FADE
  v_color = vec4(u_color.rgb, u_color.a * a_uvm.z);   // glows and shadow strengths
#elif EMISSIVE
  v_color = u_color;
#else
  // marks: light on dark bodies, dark on light ones
  vec3 base = u_color.rgb;
  float lum = dot(base, vec3(0.299, 0.587, 0.114));
  vec3 mark_c = lum < 0.45 ? vec3(0.80, 0.80, 0.78) : base * 0.45;
  base = mix(base, mark_c, clamp(a_uvm.z * u_mark, 0.0, 1.0));
  // sky/ground ambient, a fill light from the IOPort side, the key light from the back left
  vec3 n = normalize(u_nmat * a_nrm);
  vec3 ambient = mix(vec3(0.33, 0.34, 0.36), vec3(0.50, 0.52, 0.55), 0.5 + 0.5 * n.z);
  float fill = 0.30 * max(dot(n, u_fill_dir), 0.0);
  float key = 0.50 * max(dot(n, u_key_dir), 0.0);
  v_color = vec4(base * (ambient + fill + key), u_color.a);
#endif
#if LABEL
  v_uv = a_uvm.xy;
#endif
}
)";

const char* kSceneFs = R"(
in vec4 v_color;
#if LABEL
in vec2 v_uv;
uniform sampler2D u_label;   // coverage in .r
#endif
out vec4 o_color;
void main() {
  o_color = v_color;
#if LABEL
  o_color.a *= texture(u_label, v_uv).r;
#endif
}
)";

// --- meshes --------------------------------------------------------------------------------------

struct Vtx {
  float p[3], n[3], uvm[3];
};

struct MeshRange {
  GLint first = 0;
  GLsizei count = 0;
};

void push(std::vector<Vtx>& v, Vec3 p, Vec3 n, double u, double w, double mark) {
  v.push_back({{float(p.x), float(p.y), float(p.z)}, {float(n.x), float(n.y), float(n.z)},
               {float(u), float(w), float(mark)}});
}

// the unit cube [-1, 1]^3, 6 faces of 2 triangles
void make_cube(std::vector<Vtx>& v) {
  for (int axis = 0; axis < 3; ++axis)
    for (int sign = -1; sign <= 1; sign += 2) {
      auto corner = [&](double a, double b) {
        double c[3];
        c[axis] = sign;
        c[(axis + 1) % 3] = a;
        c[(axis + 2) % 3] = b;
        return Vec3{c[0], c[1], c[2]};
      };
      double nn[3] = {0, 0, 0};
      nn[axis] = sign;
      const Vec3 n{nn[0], nn[1], nn[2]};
      const Vec3 q[4] = {corner(-1, -1), corner(1, -1), corner(1, 1), corner(-1, 1)};
      for (int i : {0, 1, 2, 0, 2, 3}) push(v, q[i], n, 0, 0, 0);
    }
}

// the unit cylinder (radius 1, z in [-1, 1]) with n segments. With marks: 4 light stripes on the
// tread and caps with a hub, 4 spokes and a plain rim, so a turning wheel shows its rotation.
void make_cylinder_n(std::vector<Vtx>& v, int n, bool marks) {
  auto ang = [&](int i) { return 2.0 * std::numbers::pi * i / n; };
  const int spoke = n / 4;  // segments between stripes
  for (int i = 0; i < n; ++i) {
    const double a0 = ang(i), a1 = ang(i + 1);
    const Vec3 n0{std::cos(a0), std::sin(a0), 0}, n1{std::cos(a1), std::sin(a1), 0};
    const double mark = marks && i % spoke == 0 ? 1.0 : 0.0;
    const Vec3 p00 = n0 + Vec3{0, 0, -1}, p10 = n1 + Vec3{0, 0, -1}, p01 = n0 + Vec3{0, 0, 1}, p11 = n1 + Vec3{0, 0, 1};
    push(v, p00, n0, 0, 0, mark), push(v, p10, n1, 0, 0, mark), push(v, p11, n1, 0, 0, mark);
    push(v, p00, n0, 0, 0, mark), push(v, p11, n1, 0, 0, mark), push(v, p01, n0, 0, 0, mark);
    // caps as rings: hub (0 .. 0.3), spokes (0.3 .. 0.85), rim (0.85 .. 1); one fan without marks
    for (int side = -1; side <= 1; side += 2) {
      const Vec3 cn{0, 0, double(side)};
      const double rings_m[4] = {0.0, 0.3, 0.85, 1.0}, rings_p[2] = {0.0, 1.0};
      const double marks_m[3] = {0.75, mark, 0.0}, marks_p[1] = {0.0};
      const double* rings = marks ? rings_m : rings_p;
      const double* mk = marks ? marks_m : marks_p;
      for (int r = 0; r < (marks ? 3 : 1); ++r) {
        const Vec3 i0 = Vec3{std::cos(a0) * rings[r], std::sin(a0) * rings[r], double(side)};
        const Vec3 i1 = Vec3{std::cos(a1) * rings[r], std::sin(a1) * rings[r], double(side)};
        const Vec3 o0 = Vec3{std::cos(a0) * rings[r + 1], std::sin(a0) * rings[r + 1], double(side)};
        const Vec3 o1 = Vec3{std::cos(a1) * rings[r + 1], std::sin(a1) * rings[r + 1], double(side)};
        push(v, i0, cn, 0, 0, mk[r]), push(v, o0, cn, 0, 0, mk[r]), push(v, o1, cn, 0, 0, mk[r]);
        if (r > 0) push(v, i0, cn, 0, 0, mk[r]), push(v, o1, cn, 0, 0, mk[r]), push(v, i1, cn, 0, 0, mk[r]);
      }
    }
  }
}
void make_cylinder(std::vector<Vtx>& v) { make_cylinder_n(v, 20, true); }
void make_cylinder_lo(std::vector<Vtx>& v) { make_cylinder_n(v, 8, false); }

// a unit disc in the xy plane, weight 1 at the centre fading to 0 at the rim (glows)
void make_disc(std::vector<Vtx>& v) {
  const int n = 20;
  for (int i = 0; i < n; ++i) {
    const double a0 = 2 * std::numbers::pi * i / n, a1 = 2 * std::numbers::pi * (i + 1) / n;
    push(v, {0, 0, 0}, {0, 0, 1}, 0, 0, 1);
    push(v, {std::cos(a0), std::sin(a0), 0}, {0, 0, 1}, 0, 0, 0);
    push(v, {std::cos(a1), std::sin(a1), 0}, {0, 0, 1}, 0, 0, 0);
  }
}

// the unit sphere with the given stacks and slices
void make_sphere_n(std::vector<Vtx>& v, int stacks, int slices) {
  auto pt = [&](int s, int k) {
    const double th = std::numbers::pi * s / stacks, ph = 2 * std::numbers::pi * k / slices;
    return Vec3{std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)};
  };
  for (int s = 0; s < stacks; ++s)
    for (int k = 0; k < slices; ++k) {
      const Vec3 a = pt(s, k), b = pt(s + 1, k), c = pt(s + 1, k + 1), d = pt(s, k + 1);
      // the poles' quads are triangles
      if (s > 0) for (const Vec3& p : {a, b, c}) push(v, p, p, 0, 0, 0);
      if (s + 1 < stacks) for (const Vec3& p : {a, c, d}) push(v, p, p, 0, 0, 0);
    }
}
void make_sphere(std::vector<Vtx>& v) { make_sphere_n(v, 8, 14); }
void make_sphere_lo(std::vector<Vtx>& v) { make_sphere_n(v, 4, 6); }

// a unit quad in the xy plane facing +z; texture v = 0 at the top (+y) edge
void make_quad(std::vector<Vtx>& v) {
  const Vec3 n{0, 0, 1};
  const Vec3 q[4] = {{-1, -1, 0}, {1, -1, 0}, {1, 1, 0}, {-1, 1, 0}};
  const double uv[4][2] = {{0, 1}, {1, 1}, {1, 0}, {0, 0}};
  for (int i : {0, 1, 2, 0, 2, 3}) push(v, q[i], n, uv[i][0], uv[i][1], 0);
}

// --- per-frame draw items ------------------------------------------------------------------------

// *_lo: few triangles, for beams and shadows (llvmpipe pays for every triangle set up)
enum class MeshId { cube, cylinder, sphere, quad, cylinder_lo, sphere_lo, disc };
constexpr int kMeshes = 7;

struct DrawItem {
  MeshId mesh = MeshId::cube;
  Mat4 model;
  sim::Rgba color;
  int features = 0;     // Feature flags of the program that draws it
  float mark = 0;
  bool casts = true;    // casts a shadow on the floor
  bool floor = false;   // the floor itself: drawn last among opaque items
  bool receives = false;  // a floor marking: shadows fall on it
  GLuint texture = 0;   // label texture
  double depth = 0;     // view depth of the centre, for sorting
  size_t order = 0;     // scene order, the tie-breaker
  enum Part : std::uint8_t { body, halo, label, rod, dot } part = body;  // which of its source's items
};

// everything that decides the pixels an item draws (its place in the drawing order follows from
// depth and order)
bool same_item(const DrawItem& a, const DrawItem& b) {
  return a.mesh == b.mesh && a.model.m == b.model.m && a.color.r == b.color.r && a.color.g == b.color.g &&
         a.color.b == b.color.b && a.color.a == b.color.a && a.features == b.features && a.mark == b.mark &&
         a.casts == b.casts && a.floor == b.floor && a.receives == b.receives && a.texture == b.texture &&
         a.depth == b.depth && a.order == b.order && a.part == b.part;
}

// an item's identity from frame to frame: its source's place in the scene and its part of it
std::uint64_t key_of(const DrawItem& it) { return (static_cast<std::uint64_t>(it.order) << 3) | it.part; }

// a rectangle of window pixels, GL's way up (row 0 at the bottom): [x0, x1) x [y0, y1)
struct Rect {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool empty() const { return x0 >= x1 || y0 >= y1; }
  long area() const { return empty() ? 0 : static_cast<long>(x1 - x0) * (y1 - y0); }
};
Rect unite(const Rect& a, const Rect& b) {
  if (a.empty()) return b;
  if (b.empty()) return a;
  return {std::min(a.x0, b.x0), std::min(a.y0, b.y0), std::max(a.x1, b.x1), std::max(a.y1, b.y1)};
}
bool near_each_other(const Rect& a, const Rect& b, int gap) {
  return a.x0 <= b.x1 + gap && b.x0 <= a.x1 + gap && a.y0 <= b.y1 + gap && b.y0 <= a.y1 + gap;
}

// the window pixels that points (hold frame) can touch once projected, with a margin of 2 px for
// anti-aliased edges and rounding, clipped to the window; the whole window when a point is behind
// the eye or not finite (the projection then says nothing)
template <class Points>
Rect window_rect(const Mat4& view_proj, const Points& pts, int w, int h) {
  const Rect whole{0, 0, w, h};
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const Vec3& p : pts) {
    const auto c = view_proj.transform4(p);
    if (!(c[3] > 1e-6) || !std::isfinite(c[0]) || !std::isfinite(c[1])) return whole;
    const double x = (c[0] / c[3] * 0.5 + 0.5) * w, y = (c[1] / c[3] * 0.5 + 0.5) * h;
    x0 = std::min(x0, x), x1 = std::max(x1, x), y0 = std::min(y0, y), y1 = std::max(y1, y);
  }
  if (x1 < x0) return {};
  const double m = 2.0;
  Rect r{static_cast<int>(std::floor(std::max(x0 - m, 0.0))), static_cast<int>(std::floor(std::max(y0 - m, 0.0))),
         static_cast<int>(std::ceil(std::min(x1 + m, double(w)))), static_cast<int>(std::ceil(std::min(y1 + m, double(h))))};
  return r.empty() ? Rect{} : r;
}

// the corners of a mesh's local bounds (the unit cube, flat for the quad and the disc) placed by a model
std::array<Vec3, 8> placed_corners(MeshId mesh, const Mat4& model) {
  const bool flat = mesh == MeshId::quad || mesh == MeshId::disc;
  std::array<Vec3, 8> c;
  for (int i = 0; i < 8; ++i)
    c[i] = model.transform_point({(i & 1) ? 1.0 : -1.0, (i & 2) ? 1.0 : -1.0, flat ? 0.0 : (i & 4) ? 1.0 : -1.0});
  return c;
}

// 3x3 inverse-transpose of a model matrix's linear part (the normal matrix), column-major
std::array<float, 9> normal_matrix(const Mat4& m) {
  const double a = m.at(0, 0), b = m.at(0, 1), c = m.at(0, 2);
  const double d = m.at(1, 0), e = m.at(1, 1), f = m.at(1, 2);
  const double g = m.at(2, 0), h = m.at(2, 1), i = m.at(2, 2);
  // cofactors; inverse-transpose = cofactor matrix / det
  const double A = e * i - f * h, B = -(d * i - f * g), C = d * h - e * g;
  const double D = -(b * i - c * h), E = a * i - c * g, F = -(a * h - b * g);
  const double G = b * f - c * e, H = -(a * f - c * d), I = a * e - b * d;
  const double det = a * A + b * B + c * C;
  const double k = std::abs(det) > 1e-30 ? 1.0 / det : 0.0;
  return {float(A * k), float(D * k), float(G * k), float(B * k), float(E * k),
          float(H * k), float(C * k), float(F * k), float(I * k)};
}

std::array<float, 16> to_float(const Mat4& m) {
  std::array<float, 16> f{};
  for (int i = 0; i < 16; ++i) f[i] = static_cast<float>(m.m[i]);
  return f;
}

Vec3 column(const Mat4& m, int c) { return {m.at(0, c), m.at(1, c), m.at(2, c)}; }

Mat4 basis(const Vec3& x, const Vec3& y, const Vec3& z, const Vec3& t) {
  Mat4 m;
  const Vec3 cols[4] = {x, y, z, t};
  for (int c = 0; c < 4; ++c) m.at(0, c) = cols[c].x, m.at(1, c) = cols[c].y, m.at(2, c) = cols[c].z;
  return m;
}

bool finite_body(const sim::VisualBody& b) {
  for (double v : b.pos)
    if (!std::isfinite(v)) return false;
  for (double v : b.quat)
    if (!std::isfinite(v)) return false;
  for (double v : b.half)
    if (!std::isfinite(v) || v <= 0) return false;
  return b.color.a > 0.001f;
}

bool same_rgba(const sim::Rgba& a, const sim::Rgba& b) { return a.r == b.r && a.g == b.g && a.b == b.b && a.a == b.a; }

// whether two scenes draw the same pixels: everything the backend reads (the HUD is not its part)
bool same_drawing(const sim::SceneView& a, const sim::SceneView& b) {
  if (a.hold_w_m != b.hold_w_m || a.hold_h_m != b.hold_h_m || a.cell_m != b.cell_m || a.cols != b.cols ||
      a.rows != b.rows || a.robot_x != b.robot_x || a.robot_y != b.robot_y || a.robot_yaw_rad != b.robot_yaw_rad ||
      a.bodies.size() != b.bodies.size() || a.beams.size() != b.beams.size())
    return false;
  for (size_t i = 0; i < a.bodies.size(); ++i) {
    const sim::VisualBody &x = a.bodies[i], &y = b.bodies[i];
    if (x.shape != y.shape || x.half != y.half || x.pos != y.pos || x.quat != y.quat || !same_rgba(x.color, y.color) ||
        x.emissive != y.emissive || x.label != y.label || x.role != y.role)
      return false;
  }
  for (size_t i = 0; i < a.beams.size(); ++i)
    if (a.beams[i].from != b.beams[i].from || a.beams[i].to != b.beams[i].to || !same_rgba(a.beams[i].color, b.beams[i].color))
      return false;
  return true;
}

float luminance(const sim::Rgba& c) { return 0.299f * c.r + 0.587f * c.g + 0.114f * c.b; }

// flat things lying on the floor (markings): they receive shadows and cast none
bool floor_marking(const sim::VisualBody& b) {
  return b.role == sim::BodyRole::floor || b.role == sim::BodyRole::home || b.role == sim::BodyRole::ioport || (b.pos[2] + b.half[2] < 0.01 && b.pos[2] > -0.05);
}

// the points whose flattened convex hull is a body's shadow (all shapes are convex), local frame
const std::vector<Vec3>& proxy_points(MeshId mesh) {
  static const std::vector<Vec3> cube = [] {
    std::vector<Vec3> p;
    for (int i = 0; i < 8; ++i) p.push_back({(i & 1) ? 1.0 : -1.0, (i & 2) ? 1.0 : -1.0, (i & 4) ? 1.0 : -1.0});
    return p;
  }();
  static const std::vector<Vec3> cylinder = [] {
    std::vector<Vec3> p;
    for (int i = 0; i < 12; ++i)
      for (double z : {-1.0, 1.0}) p.push_back({std::cos(i * std::numbers::pi / 6), std::sin(i * std::numbers::pi / 6), z});
    return p;
  }();
  static const std::vector<Vec3> sphere = [] {
    std::vector<Vec3> p = {{0, 0, 1}, {0, 0, -1}};
    for (int s = 1; s < 4; ++s)
      for (int k = 0; k < 8; ++k) {
        const double th = std::numbers::pi * s / 4, ph = std::numbers::pi * k / 4;
        p.push_back({std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)});
      }
    return p;
  }();
  return mesh == MeshId::cube || mesh == MeshId::quad ? cube : (mesh == MeshId::cylinder || mesh == MeshId::cylinder_lo) ? cylinder : sphere;
}

struct P2 {
  double x, y;
  double w = 0;  // penumbra width at this point, m
};

// convex hull, counter-clockwise (Andrew's monotone chain); fixed order in, fixed order out
std::vector<P2> convex_hull(std::vector<P2> pts) {
  std::sort(pts.begin(), pts.end(), [](const P2& a, const P2& b) { return a.x != b.x ? a.x < b.x : a.y < b.y; });
  if (pts.size() < 3) return pts;
  auto turn = [](const P2& o, const P2& a, const P2& b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); };
  std::vector<P2> h(2 * pts.size());
  size_t k = 0;
  for (size_t i = 0; i < pts.size(); ++i) {
    while (k >= 2 && turn(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  for (size_t i = pts.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && turn(h[k - 2], h[k - 1], pts[i]) <= 0) --k;
    h[k++] = pts[i];
  }
  h.resize(k - 1);
  return h;
}

constexpr double kShadowPlane = 0.006;  // m above the floor: where shadow outlines are taken
constexpr double kGridZ = 0.0;          // m: grid lines lie on the floor
constexpr double kShadowDepth = 0.30;   // the share of a floor pixel's brightness lost in full shadow

// --- the backend ---------------------------------------------------------------------------------

class OsMesaRenderer final : public Renderer::Impl {
 public:
  explicit OsMesaRenderer(const RenderOptions& o) : w_(o.width), h_(o.height), samples_(o.samples) { opts = o; }

  // context, meshes, targets; throws std::runtime_error with the reason when one fails (the
  // destructor then frees what was made)
  void init() {
    const int attrs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_STENCIL_BITS, 8,
                         OSMESA_ACCUM_BITS, 0, OSMESA_PROFILE, OSMESA_COMPAT_PROFILE,
                         OSMESA_CONTEXT_MAJOR_VERSION, 3, OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
    ctx_ = OSMesaCreateContextAttribs(attrs, nullptr);
    if (!ctx_) throw std::runtime_error("OSMesaCreateContextAttribs failed (no OpenGL 3.3 from Mesa)");
    fb_.assign(static_cast<size_t>(w_) * h_ * 4, 0);
    make_current();
    info_ = std::string("OSMesa: ") + reinterpret_cast<const char*>(glGetString(GL_RENDERER)) + ", GL " +
            reinterpret_cast<const char*>(glGetString(GL_VERSION));
    GLint max_samples = 1;
    glGetIntegerv(GL_MAX_SAMPLES, &max_samples);
    samples_ = std::min(samples_, std::max(1, static_cast<int>(max_samples)));
    info_ += ", " + std::to_string(samples_) + "x MSAA";
    make_meshes();
    make_targets();
    for (int flags : {0, int(kLabel), int(kEmissive), int(kFade)}) program(flags);  // compile up front: errors show here
    if (GLenum e = glGetError(); e != GL_NO_ERROR)
      throw std::runtime_error("OpenGL error " + std::to_string(e) + " at start-up");
  }

  ~OsMesaRenderer() override {
    if (!ctx_) return;
    if (OSMesaMakeCurrent(ctx_, fb_.data(), GL_UNSIGNED_BYTE, w_, h_)) {
      for (auto& [text, label] : labels_) glDeleteTextures(1, &label.tex);
      for (auto& [flags, prog] : programs_) glDeleteProgram(prog.id);
      glDeleteRenderbuffers(2, msaa_rb_);
      glDeleteFramebuffers(1, &msaa_fbo_);
      glDeleteBuffers(1, &vbo_);
      glDeleteBuffers(1, &grid_vbo_);
      glDeleteBuffers(1, &shadow_vbo_);
      glDeleteVertexArrays(1, &vao_);
      glDeleteVertexArrays(1, &grid_vao_);
      glDeleteVertexArrays(1, &shadow_vao_);
    }
    OSMesaDestroyContext(ctx_);
  }

  bool available() const override { return true; }
  std::string info() const override { return info_; }

  // Only what changed is drawn again. A pixel's colour depends only on the items that cover it,
  // drawn in their order (depth, then scene order: the same for the items that did not change) with
  // per-pixel tests and blends: where no changed item (as it was and as it is), nor its shadow,
  // falls, the last frame's pixel is the pixel. The changed regions are cleared and drawn whole
  // (every item, clipped by the scissor), and only they are read back. The whole picture is drawn
  // for the first frame, another camera or grid, with anti-aliasing, and when the changes cover
  // most of it. render_bench --hashes checks the pixels against drawing every frame in full.
  void render(const sim::SceneView& scene, CameraView camera, Image& out) override {
    draw_frame(scene, camera);
    out.width = rgb_.width;
    out.height = rgb_.height;
    out.rgb.assign(rgb_.rgb.begin(), rgb_.rgb.end());
  }

  // the frame into rgb_
  void draw_frame(const sim::SceneView& scene, CameraView camera) {
    // nothing drawn has changed since the last frame (a robot at rest, a pause): the last
    // picture stands; only the HUD (drawn by the caller) differs
    if (!rgba_.empty() && camera == last_camera_ && same_drawing(scene, last_scene_)) return;
    make_current();
    const detail::Camera cam = detail::make_camera(scene, camera, w_, h_, detail::scene_region_width(opts));
    build_items(scene, cam);
    const bool shadows = opts.shadows && shadow_geometry(cam.view_proj);
    const auto grid_before = grid_key_;
    grid_lines(scene);
    std::vector<Drawn> drawn = drawn_items(cam.view_proj);
    const Rect whole{0, 0, w_, h_};
    const bool full = rgba_.empty() || !opts.incremental || samples_ > 1 || camera != last_camera_ || cam.view_proj.m != last_view_proj_.m ||
                      grid_key_ != grid_before || labels_reset_;
    std::vector<Rect> regions = full ? std::vector<Rect>{whole} : changed_regions(drawn_, drawn);
    long area = 0;
    for (const Rect& r : regions) area += r.area();
    if (area * 10 > whole.area() * 6) regions = {whole};  // most of it: one pass without a scissor
    if (rgba_.empty()) {
      rgba_.assign(static_cast<size_t>(w_) * h_ * 4, 0);
      rgb_ = Image(w_, h_);
    }
    for (const Rect& r : regions) scene_pass(scene, cam, shadows, regions.size() == 1 && r.area() == whole.area() ? nullptr : &r);
    for (const Rect& r : regions) read_back(r);
    last_camera_ = camera;
    last_scene_ = scene;
    last_view_proj_ = cam.view_proj;
    drawn_ = std::move(drawn);
    labels_reset_ = false;
  }

 private:
  struct Label {
    GLuint tex = 0;
    double aspect = 1;  // width / height of the bitmap
  };
  struct Program {
    GLuint id = 0;
    GLint model = -1, nmat = -1, view_proj = -1, color = -1, mark = -1, key = -1, fill = -1, label = -1;
  };

  void make_current() {
    if (!OSMesaMakeCurrent(ctx_, fb_.data(), GL_UNSIGNED_BYTE, w_, h_))
      throw std::runtime_error("OSMesaMakeCurrent failed");
  }

  static GLuint compile(GLenum type, const std::string& src) {
    const GLuint s = glCreateShader(type);
    const char* p = src.c_str();
    glShaderSource(s, 1, &p, nullptr);
    glCompileShader(s);
    GLint ok = 0;
    glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
    if (!ok) {
      char log[2048] = {};
      glGetShaderInfoLog(s, sizeof log, nullptr, log);
      glDeleteShader(s);
      throw std::runtime_error(std::string("shader does not compile: ") + log);
    }
    return s;
  }

  static GLuint link(const std::string& vs, const std::string& fs) {
    const GLuint v = compile(GL_VERTEX_SHADER, vs), f = compile(GL_FRAGMENT_SHADER, fs), p = glCreateProgram();
    glAttachShader(p, v);
    glAttachShader(p, f);
    glLinkProgram(p);
    glDeleteShader(v);
    glDeleteShader(f);
    GLint ok = 0;
    glGetProgramiv(p, GL_LINK_STATUS, &ok);
    if (!ok) {
      char log[2048] = {};
      glGetProgramInfoLog(p, sizeof log, nullptr, log);
      glDeleteProgram(p);
      throw std::runtime_error(std::string("shader program does not link: ") + log);
    }
    return p;
  }

  // the scene program with these features (compiled on first use)
  const Program& program(int flags) {
    auto it = programs_.find(flags);
    if (it != programs_.end()) return it->second;
    const std::string defs = std::string("#version 330\n#define LABEL ") + ((flags & kLabel) ? "1" : "0") +
                             "\n#define EMISSIVE " + ((flags & kEmissive) ? "1" : "0") + "\n#define FADE " +
                             ((flags & kFade) ? "1" : "0") + "\n";
    Program p;
    p.id = link(defs + kSceneVs, defs + kSceneFs);
    auto loc = [&](const char* n) { return glGetUniformLocation(p.id, n); };
    p.model = loc("u_model"), p.nmat = loc("u_nmat"), p.view_proj = loc("u_view_proj"), p.color = loc("u_color");
    p.mark = loc("u_mark"), p.key = loc("u_key_dir"), p.fill = loc("u_fill_dir"), p.label = loc("u_label");
    return programs_.emplace(flags, p).first->second;
  }

  static void vertex_layout() {
    for (GLuint i = 0; i < 3; ++i) {
      glEnableVertexAttribArray(i);
      glVertexAttribPointer(i, 3, GL_FLOAT, GL_FALSE, sizeof(Vtx), reinterpret_cast<void*>(i * 3 * sizeof(float)));
    }
  }

  void make_meshes() {
    std::vector<Vtx> v;
    auto add = [&](MeshId id, void (*make)(std::vector<Vtx>&)) {
      const size_t first = v.size();
      make(v);
      meshes_[static_cast<int>(id)] = {static_cast<GLint>(first), static_cast<GLsizei>(v.size() - first)};
    };
    add(MeshId::cube, make_cube);
    add(MeshId::cylinder, make_cylinder);
    add(MeshId::sphere, make_sphere);
    add(MeshId::quad, make_quad);
    add(MeshId::cylinder_lo, make_cylinder_lo);
    add(MeshId::sphere_lo, make_sphere_lo);
    add(MeshId::disc, make_disc);
    glGenVertexArrays(1, &vao_);
    glBindVertexArray(vao_);
    glGenBuffers(1, &vbo_);
    glBindBuffer(GL_ARRAY_BUFFER, vbo_);
    glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.size() * sizeof(Vtx)), v.data(), GL_STATIC_DRAW);
    vertex_layout();
    // buffers of their own for the grid lines (filled when the grid changes) and the shadows
    // (every frame)
    glGenVertexArrays(1, &grid_vao_);
    glBindVertexArray(grid_vao_);
    glGenBuffers(1, &grid_vbo_);
    glBindBuffer(GL_ARRAY_BUFFER, grid_vbo_);
    vertex_layout();
    glGenVertexArrays(1, &shadow_vao_);
    glBindVertexArray(shadow_vao_);
    glGenBuffers(1, &shadow_vbo_);
    glBindBuffer(GL_ARRAY_BUFFER, shadow_vbo_);
    vertex_layout();
    glBindVertexArray(vao_);
  }

  void make_targets() {
    // the multisampled colour + depth/stencil target (with 1 sample the OSMesa buffer is used)
    if (samples_ <= 1) return;
    glGenFramebuffers(1, &msaa_fbo_);
    glBindFramebuffer(GL_FRAMEBUFFER, msaa_fbo_);
    glGenRenderbuffers(2, msaa_rb_);
    glBindRenderbuffer(GL_RENDERBUFFER, msaa_rb_[0]);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples_, GL_RGBA8, w_, h_);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, msaa_rb_[0]);
    glBindRenderbuffer(GL_RENDERBUFFER, msaa_rb_[1]);
    glRenderbufferStorageMultisample(GL_RENDERBUFFER, samples_, GL_DEPTH24_STENCIL8, w_, h_);
    glFramebufferRenderbuffer(GL_FRAMEBUFFER, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, msaa_rb_[1]);
    if (glCheckFramebufferStatus(GL_FRAMEBUFFER) != GL_FRAMEBUFFER_COMPLETE)
      throw std::runtime_error("the multisampled framebuffer is incomplete");
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
  }

  // the texture of a label string (rasterised once), or tex = 0 when there is no font
  const Label& label(const std::string& text) {
    auto it = labels_.find(text);
    if (it != labels_.end()) return it->second;
    if (labels_.size() > 512) {  // bounded: drop all and start over
      for (auto& [t, l] : labels_) glDeleteTextures(1, &l.tex);
      labels_.clear();
      labels_reset_ = true;  // texture names may come back for other texts: the next frame is drawn whole
    }
    Label l;
    const detail::AlphaBitmap bm = detail::rasterize_text(text, Font::sans_bold, 48, 4);
    if (bm.w > 0) {
      glGenTextures(1, &l.tex);
      glBindTexture(GL_TEXTURE_2D, l.tex);
      glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
      glTexImage2D(GL_TEXTURE_2D, 0, GL_R8, bm.w, bm.h, 0, GL_RED, GL_UNSIGNED_BYTE, bm.a.data());
      glGenerateMipmap(GL_TEXTURE_2D);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
      glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
      l.aspect = static_cast<double>(bm.w) / bm.h;
    }
    return labels_.emplace(text, l).first->second;
  }

  // a label decal on the body's upward face, reading left to right from the IOPort side
  void add_label(const sim::VisualBody& b, const Mat4& rot, size_t order, double depth) {
    const Label& l = label(b.label);
    if (!l.tex) return;
    // the local axis pointing most upward gives the face; of the other two, the one closest to
    // the hold's x axis runs along the text
    int up_axis = 2;
    double best = -2, sign = 1;
    for (int a = 0; a < 3; ++a)
      for (double s : {1.0, -1.0})
        if (column(rot, a).z * s > best) best = column(rot, a).z * s, up_axis = a, sign = s;
    const int a1 = (up_axis + 1) % 3, a2 = (up_axis + 2) % 3;
    const int along = std::abs(column(rot, a1).x) >= std::abs(column(rot, a2).x) ? a1 : a2;
    const int across = along == a1 ? a2 : a1;
    const Vec3 n = column(rot, up_axis) * sign;
    Vec3 right = column(rot, along);
    if (right.x < 0) right = right * -1.0;
    const Vec3 up = detail::cross(right, n);  // toward the back wall for an upright body
    const double face_w = 2 * b.half[along], face_d = 2 * b.half[across];
    const double th = std::min(face_d * 0.42, face_w * 0.86 / l.aspect), tw = th * l.aspect;
    const Vec3 c = Vec3{b.pos[0], b.pos[1], b.pos[2]} + n * (b.half[up_axis] + 0.0008);
    DrawItem it;
    it.mesh = MeshId::quad;
    it.model = basis(right * (tw * 0.5), up * (th * 0.5), n, c);
    it.color = luminance(b.color) > 0.55f ? sim::Rgba{0.08f, 0.08f, 0.08f, 0.95f} : sim::Rgba{0.97f, 0.97f, 0.93f, 0.97f};
    it.features = kLabel;
    it.part = DrawItem::label;
    it.casts = false;
    it.texture = l.tex;
    it.depth = depth;
    it.order = order;
    labels_items_.push_back(it);
  }

  // an item of a frame with the window pixels it and its shadow can touch
  struct Drawn {
    std::uint64_t key = 0;
    DrawItem item;
    Rect rect, shadow;
  };

  // this frame's items by key (cur_shadow_ filled for it)
  std::vector<Drawn> drawn_items(const Mat4& view_proj) const {
    std::vector<Drawn> d;
    for (const auto* list : {&opaque_, &translucent_, &labels_items_})
      for (const DrawItem& it : *list) {
        Drawn x;
        x.key = key_of(it);
        x.item = it;
        x.rect = window_rect(view_proj, placed_corners(it.mesh, it.model), w_, h_);
        auto sh = std::lower_bound(cur_shadow_.begin(), cur_shadow_.end(), x.key,
                                   [](const auto& e, std::uint64_t k) { return e.first < k; });
        if (sh != cur_shadow_.end() && sh->first == x.key) x.shadow = sh->second;
        d.push_back(std::move(x));
      }
    std::sort(d.begin(), d.end(), [](const Drawn& a, const Drawn& b) { return a.key < b.key; });
    return d;
  }

  // the regions where the items of two frames differ: each changed, new or gone item's rectangle
  // and its shadow's, as it was and as it is; rectangles that touch or nearly do are merged
  static std::vector<Rect> changed_regions(const std::vector<Drawn>& before, const std::vector<Drawn>& now) {
    std::vector<Rect> rs;
    auto add = [&](const Drawn& d) {
      for (const Rect& r : {d.rect, d.shadow})
        if (!r.empty()) rs.push_back(r);
    };
    size_t i = 0, j = 0;
    while (i < before.size() || j < now.size()) {
      if (j == now.size() || (i < before.size() && before[i].key < now[j].key)) {
        add(before[i++]);
      } else if (i == before.size() || now[j].key < before[i].key) {
        add(now[j++]);
      } else {
        if (!same_item(before[i].item, now[j].item)) add(before[i]), add(now[j]);
        ++i, ++j;
      }
    }
    for (bool merged = true; merged;) {
      merged = false;
      for (size_t a = 0; a < rs.size() && !merged; ++a)
        for (size_t b = a + 1; b < rs.size() && !merged; ++b)
          if (near_each_other(rs[a], rs[b], 16)) {
            rs[a] = unite(rs[a], rs[b]);
            rs.erase(rs.begin() + static_cast<std::ptrdiff_t>(b));
            merged = true;
          }
    }
    return rs;
  }

  void build_items(const sim::SceneView& scene, const detail::Camera& cam) {
    opaque_.clear();
    translucent_.clear();
    labels_items_.clear();
    auto depth_of = [&](const Vec3& p) { return cam.view_proj.transform4(p)[3]; };
    size_t order = 0;
    for (const sim::VisualBody& b : scene.bodies) {
      ++order;
      if (!finite_body(b)) continue;
      const Vec3 pos{b.pos[0], b.pos[1], b.pos[2]};
      const Mat4 rot = detail::rotation(b.quat);
      DrawItem it;
      it.mesh = b.shape == sim::Shape::box ? MeshId::cube : b.shape == sim::Shape::cylinder ? MeshId::cylinder : MeshId::sphere;
      it.model = detail::translation(pos) * rot * detail::scaling({b.half[0], b.half[1], b.half[2]});
      it.color = b.color;
      it.floor = b.role == sim::BodyRole::floor;
      it.features = b.emissive ? kEmissive : 0;
      it.mark = it.mesh != MeshId::cylinder ? 0.0f : b.role == sim::BodyRole::wheel ? 1.0f : 0.35f;
      it.casts = !floor_marking(b) && !b.emissive && b.color.a > 0.5f;
      it.receives = floor_marking(b);
      it.depth = depth_of(pos);
      it.order = order;
      (b.color.a < 0.999f ? translucent_ : opaque_).push_back(it);
      // a glow around emissive lamps: a disc facing the eye, fading outward
      if (b.emissive && b.shape != sim::Shape::cylinder) {
        DrawItem halo = it;
        const double r = 2.6 * std::max({b.half[0], b.half[1], b.half[2]});
        const Vec3 n = detail::normalize(cam.eye - pos);
        const Vec3 x = detail::normalize(detail::cross(std::abs(n.z) < 0.95 ? Vec3{0, 0, 1} : Vec3{0, 1, 0}, n));
        const Vec3 y = detail::cross(n, x);
        halo.mesh = MeshId::disc;
        halo.model = basis(x * r, y * r, n, pos + n * 0.01);
        halo.features = kFade;
        halo.color.a = 0.55f * b.color.a;
        halo.casts = false;
        halo.part = DrawItem::halo;
        translucent_.push_back(halo);
      }
      if (!b.label.empty()) add_label(b, rot, order, it.depth);
    }
    // beams: a thin emissive rod with a dot where it ends
    for (const sim::Beam& bm : scene.beams) {
      ++order;
      const Vec3 from{bm.from[0], bm.from[1], bm.from[2]}, to{bm.to[0], bm.to[1], bm.to[2]};
      const Vec3 d = to - from;
      const double len = detail::length(d);
      if (!(len > 1e-6) || !std::isfinite(len)) continue;
      const Vec3 z = d * (1.0 / len);
      const Vec3 x = detail::normalize(detail::cross(std::abs(z.z) < 0.9 ? Vec3{0, 0, 1} : Vec3{1, 0, 0}, z));
      const Vec3 y = detail::cross(z, x);
      const double r = 0.004;
      DrawItem rod;
      rod.mesh = MeshId::cylinder_lo;
      rod.model = basis(x * r, y * r, z * (len * 0.5), (from + to) * 0.5);
      rod.color = bm.color;
      rod.features = kEmissive;
      rod.casts = false;
      rod.depth = depth_of((from + to) * 0.5);
      rod.order = order;
      rod.part = DrawItem::rod;
      DrawItem dot = rod;
      dot.part = DrawItem::dot;
      dot.mesh = MeshId::sphere_lo;
      dot.model = detail::translation(to) * detail::scaling({0.012, 0.012, 0.012});
      dot.depth = depth_of(to);
      for (DrawItem* p : {&rod, &dot}) (bm.color.a < 0.999f ? translucent_ : opaque_).push_back(*p);
    }
    // opaque near to far with the floor last; translucent far to near. Scene order breaks ties:
    // the same scene always draws the same way.
    std::stable_sort(opaque_.begin(), opaque_.end(), [](const DrawItem& a, const DrawItem& b) {
      if (a.floor != b.floor) return b.floor;
      return a.depth != b.depth ? a.depth < b.depth : a.order < b.order;
    });
    std::stable_sort(translucent_.begin(), translucent_.end(), [](const DrawItem& a, const DrawItem& b) {
      return a.depth != b.depth ? a.depth > b.depth : a.order < b.order;
    });
  }

  static Vec3 key_dir() { return detail::normalize({-0.45, -0.55, 1.0}); }  // from the back left, above
  static Vec3 fill_dir() { return detail::normalize({0.35, 0.8, 0.45}); }   // from the IOPort side

  // the grid lines of the scene's cells (rebuilt only when the grid changes); vertex count
  GLsizei grid_lines(const sim::SceneView& scene) {
    const int cols = scene.cols > 0 ? scene.cols : static_cast<int>(std::lround(scene.hold_w_m / scene.cell_m));
    const int rows = scene.rows > 0 ? scene.rows : static_cast<int>(std::lround(scene.hold_h_m / scene.cell_m));
    if (!(scene.cell_m > 0) || cols <= 0 || rows <= 0 || cols > 1000 || rows > 1000) return 0;
    const std::array<double, 3> key{scene.cell_m, double(cols), double(rows)};
    if (key != grid_key_) {
      grid_key_ = key;
      std::vector<Vtx> v;
      const double w = cols * scene.cell_m, h = rows * scene.cell_m;
      for (int i = 0; i <= cols; ++i) {
        push(v, {i * scene.cell_m, 0, kGridZ}, {0, 0, 1}, 0, 0, 0);
        push(v, {i * scene.cell_m, h, kGridZ}, {0, 0, 1}, 0, 0, 0);
      }
      for (int j = 0; j <= rows; ++j) {
        push(v, {0, j * scene.cell_m, kGridZ}, {0, 0, 1}, 0, 0, 0);
        push(v, {w, j * scene.cell_m, kGridZ}, {0, 0, 1}, 0, 0, 0);
      }
      glBindBuffer(GL_ARRAY_BUFFER, grid_vbo_);
      glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(v.size() * sizeof(Vtx)), v.data(), GL_STATIC_DRAW);
      grid_count_ = static_cast<GLsizei>(v.size());
    }
    return grid_count_;
  }

  // the casters' shadows on the floor: per caster the convex hull of its stand-in points flattened
  // along the key light (all shapes are convex), filled at full strength, with a fringe fading to
  // nothing outside it whose width grows with the height of the point that cast it (a penumbra:
  // sharp where a box meets the floor, soft under the top of a wall). false when nothing casts.
  // Each caster's window rectangle goes into cur_shadow_ (by its key), for the changed regions.
  bool shadow_geometry(const Mat4& view_proj) {
    cur_shadow_.clear();
    const Vec3 k = key_dir();
    const double sx = k.x / k.z, sy = k.y / k.z;
    const double spread = 0.07;  // penumbra width per metre of height
    std::vector<Vtx>& v = shadow_v_;  // kept: its storage is used again every frame
    v.clear();
    auto tri = [&](const P2& a, double wa, const P2& b, double wb, const P2& c, double wc) {
      push(v, {a.x, a.y, kShadowPlane}, {0, 0, 1}, 0, 0, wa);
      push(v, {b.x, b.y, kShadowPlane}, {0, 0, 1}, 0, 0, wb);
      push(v, {c.x, c.y, kShadowPlane}, {0, 0, 1}, 0, 0, wc);
    };
    for (const DrawItem& it : opaque_) {
      if (!it.casts) continue;
      const size_t first = v.size();
      std::vector<P2> flat;
      for (const Vec3& q0 : proxy_points(it.mesh)) {
        const Vec3 q = it.model.transform_point(q0);
        const double h = q.z - kShadowPlane;
        flat.push_back({q.x - sx * h, q.y - sy * h, 0.004 + spread * std::max(h, 0.0)});
      }
      const std::vector<P2> hull = convex_hull(std::move(flat));
      const size_t n = hull.size();
      if (n < 3) continue;
      for (size_t j = 1; j + 1 < n; ++j) tri(hull[0], 1, hull[j], 1, hull[j + 1], 1);
      // outward normals of the edges (the hull runs counter-clockwise)
      std::vector<P2> nrm(n);
      for (size_t j = 0; j < n; ++j) {
        const P2& a = hull[j];
        const P2& b = hull[(j + 1) % n];
        const double dx = b.x - a.x, dy = b.y - a.y, l = std::max(1e-12, std::hypot(dx, dy));
        nrm[j] = {dy / l, -dx / l};
      }
      for (size_t j = 0; j < n; ++j) {
        const P2& a = hull[j];
        const P2& b = hull[(j + 1) % n];
        const P2& e = nrm[j];
        const P2 ao{a.x + e.x * a.w, a.y + e.y * a.w}, bo{b.x + e.x * b.w, b.y + e.y * b.w};
        tri(a, 1, b, 1, bo, 0);
        tri(a, 1, bo, 0, ao, 0);
        // the round corner at b, from this edge's normal to the next one's, in 3 steps
        const P2& f = nrm[(j + 1) % n];
        const double a0 = std::atan2(e.y, e.x);
        double da = std::atan2(f.y, f.x) - a0;
        while (da < 0) da += 2 * std::numbers::pi;
        for (int s = 0; s < 3; ++s) {
          const double t0 = a0 + da * s / 3, t1 = a0 + da * (s + 1) / 3;
          tri(b, 1, {b.x + std::cos(t0) * b.w, b.y + std::sin(t0) * b.w}, 0, {b.x + std::cos(t1) * b.w, b.y + std::sin(t1) * b.w}, 0);
        }
      }
      std::vector<Vec3> pts;
      pts.reserve(v.size() - first);
      for (size_t i = first; i < v.size(); ++i) pts.push_back({v[i].p[0], v[i].p[1], v[i].p[2]});
      cur_shadow_.emplace_back(key_of(it), window_rect(view_proj, pts, w_, h_));
    }
    std::sort(cur_shadow_.begin(), cur_shadow_.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    if (v.empty()) return false;
    shadow_count_ = static_cast<GLsizei>(v.size());
    glBindBuffer(GL_ARRAY_BUFFER, shadow_vbo_);
    // the buffer's storage is made again only when it must grow (new storage every frame costs
    // llvmpipe fresh pages to fault in); the vertices are replaced in place
    const auto bytes = static_cast<GLsizeiptr>(v.size() * sizeof(Vtx));
    if (bytes > shadow_capacity_) {
      shadow_capacity_ = std::max<GLsizeiptr>(bytes, 2 * shadow_capacity_);
      glBufferData(GL_ARRAY_BUFFER, shadow_capacity_, nullptr, GL_DYNAMIC_DRAW);
    }
    glBufferSubData(GL_ARRAY_BUFFER, 0, bytes, v.data());
    return true;
  }

  void draw(const DrawItem& it, const Program& p) {
    const auto m = to_float(it.model);
    glUniformMatrix4fv(p.model, 1, GL_FALSE, m.data());
    const auto n = normal_matrix(it.model);
    glUniformMatrix3fv(p.nmat, 1, GL_FALSE, n.data());
    const MeshRange& r = meshes_[static_cast<int>(it.mesh)];
    glDrawArrays(GL_TRIANGLES, r.first, r.count);
  }

  // the frame's passes; with a clip rectangle, only the pixels inside it are cleared and drawn
  // (the others keep the last frame's; nothing drawn outside it changed: see render())
  void scene_pass(const sim::SceneView& scene, const detail::Camera& cam, bool shadows, const Rect* clip) {
    glBindFramebuffer(GL_FRAMEBUFFER, samples_ > 1 ? msaa_fbo_ : 0);
    glViewport(0, 0, w_, h_);
    if (clip) {
      glEnable(GL_SCISSOR_TEST);
      glScissor(clip->x0, clip->y0, clip->x1 - clip->x0, clip->y1 - clip->y0);
    }
    glClearColor(0.055f, 0.06f, 0.07f, 0.0f);
    glClearStencil(0);
    glEnable(GL_DEPTH_TEST);
    glDepthFunc(GL_LEQUAL);
    glDepthMask(GL_TRUE);
    glStencilMask(0xFF);
    glDisable(GL_CULL_FACE);  // the display frame is a reflection: no winding assumptions
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT | GL_STENCIL_BUFFER_BIT);
    glBindVertexArray(vao_);
    const auto vp = to_float(cam.view_proj);
    const Vec3 k = key_dir(), f = fill_dir();
    int current = -1;
    const Program* p = nullptr;
    auto use = [&](int features) {
      if (features == current) return;
      // switch program and set what is common to the frame
      current = features;
      p = &program(current);
      glUseProgram(p->id);
      glUniformMatrix4fv(p->view_proj, 1, GL_FALSE, vp.data());
      glUniform3f(p->key, float(k.x), float(k.y), float(k.z));
      glUniform3f(p->fill, float(f.x), float(f.y), float(f.z));
      glUniform1i(p->label, 0);
    };
    auto draw_all = [&](const std::vector<DrawItem>& items) {
      for (const DrawItem& it : items) {
        use(it.features);
        glUniform4f(p->color, it.color.r, it.color.g, it.color.b, it.color.a);
        glUniform1f(p->mark, it.mark);
        if (it.texture) glBindTexture(GL_TEXTURE_2D, it.texture);
        draw(it, *p);
      }
    };
    // 1. opaque bodies; the stencil marks the pixels where the floor (2) or a floor marking (1)
    //    shows: the grid goes on the first, shadows on both. Alpha is left 0 for the shadow pass.
    glDisable(GL_BLEND);
    glEnable(GL_STENCIL_TEST);
    glStencilOp(GL_KEEP, GL_KEEP, GL_REPLACE);
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_FALSE);
    for (const DrawItem& it : opaque_) {
      use(it.features);
      glStencilFunc(GL_ALWAYS, it.floor ? 2 : it.receives ? 1 : 0, 0xFF);
      glUniform4f(p->color, it.color.r, it.color.g, it.color.b, it.color.a);
      glUniform1f(p->mark, it.mark);
      draw(it, *p);
    }
    glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
    glDisable(GL_STENCIL_TEST);
    // 2. label decals, pulled toward the eye
    glEnable(GL_BLEND);
    glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ZERO, GL_ONE);  // alpha untouched
    glDepthMask(GL_FALSE);
    glEnable(GL_POLYGON_OFFSET_FILL);
    glPolygonOffset(-1.0f, -2.0f);
    draw_all(labels_items_);
    glDisable(GL_POLYGON_OFFSET_FILL);
    // 3. grid lines where the floor shows (stencil 2; no depth test, so no fight with the floor):
    //    dst *= 1 - 0.3 coverage
    glBlendFunc(GL_ZERO, GL_ONE_MINUS_SRC_ALPHA);
    glDisable(GL_DEPTH_TEST);
    glEnable(GL_STENCIL_TEST);
    glStencilOp(GL_KEEP, GL_KEEP, GL_KEEP);
    if (const GLsizei n = grid_lines(scene); n > 0) {
      glStencilFunc(GL_EQUAL, 2, 0xFF);
      use(kEmissive);
      glUniform4f(p->color, 0, 0, 0, 0.30f);
      const auto id = to_float(Mat4{});
      glUniformMatrix4fv(p->model, 1, GL_FALSE, id.data());
      glEnable(GL_LINE_SMOOTH);
      glLineWidth(static_cast<float>(std::max(1.0, h_ / 600.0)));
      glBindVertexArray(grid_vao_);
      glDrawArrays(GL_LINES, 0, n);
      glBindVertexArray(vao_);
      glDisable(GL_LINE_SMOOTH);
    }
    // 4. soft shadows: their strength is gathered in the alpha channel (max, where the stencil
    //    marks the floor or a marking), then those pixels are darkened by it in one pass
    if (shadows) {
      glStencilFunc(GL_LEQUAL, 1, 0xFF);  // 1 <= stencil
      glColorMask(GL_FALSE, GL_FALSE, GL_FALSE, GL_TRUE);
      glBlendEquation(GL_MAX);
      use(kFade);
      glUniform4f(p->color, 0, 0, 0, float(kShadowDepth));
      const auto id = to_float(Mat4{});
      glUniformMatrix4fv(p->model, 1, GL_FALSE, id.data());
      glBindVertexArray(shadow_vao_);
      glDrawArrays(GL_TRIANGLES, 0, shadow_count_);
      glBlendEquation(GL_FUNC_ADD);
      // dst.rgb *= 1 - dst.a where the shadows were gathered: the same triangles again (the same
      //    samples: same vertices, same transform, same stencil test), each sample's alpha set to
      //    0 as it is darkened, so that overlapping triangles darken it once. Pixels no shadow
      //    touched keep alpha 0 and are not visited at all: a screen rectangle around the shadows
      //    (the way before, with the same result) blended about twice as many pixels.
      glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE);
      glBlendFuncSeparate(GL_ZERO, GL_ONE_MINUS_DST_ALPHA, GL_ZERO, GL_ZERO);
      use(kEmissive);
      glUniform4f(p->color, 0, 0, 0, 1);
      glUniformMatrix4fv(p->model, 1, GL_FALSE, id.data());
      glDrawArrays(GL_TRIANGLES, 0, shadow_count_);
      glBindVertexArray(vao_);
    }
    glDisable(GL_STENCIL_TEST);
    glEnable(GL_DEPTH_TEST);
    // 5. translucent bodies, far to near
    glBlendFuncSeparate(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA, GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    draw_all(translucent_);
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
    // resolve the samples into the OSMesa buffer
    if (samples_ > 1) {
      glBindFramebuffer(GL_READ_FRAMEBUFFER, msaa_fbo_);
      glBindFramebuffer(GL_DRAW_FRAMEBUFFER, 0);
      glBlitFramebuffer(0, 0, w_, h_, 0, 0, w_, h_, GL_COLOR_BUFFER_BIT, GL_NEAREST);
    }
    glBindFramebuffer(GL_FRAMEBUFFER, 0);
    if (clip) glDisable(GL_SCISSOR_TEST);
  }

  // the pixels of rectangle r from the GL buffer into rgba_ (bottom row first, as GL gives them)
  // and into rgb_ (top row first, alpha dropped)
  void read_back(const Rect& r) {
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glPixelStorei(GL_PACK_ROW_LENGTH, w_);
    glReadPixels(r.x0, r.y0, r.x1 - r.x0, r.y1 - r.y0, GL_RGBA, GL_UNSIGNED_BYTE,
                 &rgba_[(static_cast<size_t>(r.y0) * w_ + r.x0) * 4]);
    glPixelStorei(GL_PACK_ROW_LENGTH, 0);
    flip(r);
  }

  void flip(const Rect& r) {
    // GL rows run bottom up: flip while dropping alpha. Each pixel goes as one 4-byte store whose
    // last byte (alpha) the next pixel overwrites: a third of the stores of byte by byte. The last
    // pixel of a row of the rectangle is copied byte by byte (the next one is not ours to write).
    const int n = r.x1 - r.x0;
    for (int gy = r.y0; gy < r.y1; ++gy) {
      const std::uint8_t* src = &rgba_[(static_cast<size_t>(gy) * w_ + r.x0) * 4];
      std::uint8_t* dst = &rgb_.rgb[(static_cast<size_t>(h_ - 1 - gy) * w_ + r.x0) * 3];
      for (int x = 0; x + 1 < n; ++x) std::memcpy(dst + 3 * x, src + 4 * x, 4);
      if (n > 0) std::memcpy(dst + 3 * (n - 1), src + 4 * (n - 1), 3);
    }
  }

  int w_, h_, samples_;
  OSMesaContext ctx_ = nullptr;
  std::vector<std::uint8_t> fb_;
  std::vector<std::uint8_t> rgba_;  // the last frame's pixels as read back (bottom row first); empty before the first
  Image rgb_;                       // the same, top row first, without the HUD
  std::string info_;
  GLuint vao_ = 0, vbo_ = 0, grid_vao_ = 0, grid_vbo_ = 0, shadow_vao_ = 0, shadow_vbo_ = 0;
  GLsizei shadow_count_ = 0;
  GLsizeiptr shadow_capacity_ = 0;
  std::vector<Vtx> shadow_v_;
  GLuint msaa_fbo_ = 0, msaa_rb_[2] = {0, 0};
  GLsizei grid_count_ = 0;
  std::array<double, 3> grid_key_{0, 0, 0};
  MeshRange meshes_[kMeshes];
  std::map<int, Program> programs_;
  std::map<std::string, Label> labels_;
  std::vector<DrawItem> opaque_, translucent_, labels_items_;
  // what the last frame drew and with which camera (same_drawing ignores its HUD): rgba_ holds its pixels
  sim::SceneView last_scene_;
  CameraView last_camera_ = CameraView::overview;
  Mat4 last_view_proj_;
  std::vector<Drawn> drawn_;  // the last frame's items
  std::vector<std::pair<std::uint64_t, Rect>> cur_shadow_;  // this frame's casters' shadow rectangles, by key
  bool labels_reset_ = false;
};

}  // namespace

std::unique_ptr<Renderer::Impl> detail::make_osmesa(const RenderOptions& opts, std::string* why) {
  if (!detail::load_gl(why)) return nullptr;
  try {
    auto r = std::make_unique<OsMesaRenderer>(opts);
    r->init();
    return r;
  } catch (const std::exception& e) {
    if (why) *why = e.what();
    return nullptr;
  }
}

bool detail::preload_osmesa() { return detail::load_gl(nullptr); }

}  // namespace cargotwin::render
