// RGB8 images: PNG through libpng (JPEG through stb_image_write), box-filter resampling, anti-aliased 2D drawing,
// contact sheets and trajectory plots. All loops run in a fixed order: deterministic bytes.
#include "render/image.hpp"

#include <png.h>
#include <stb_image_write.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iomanip>
#include <sstream>
#include <unistd.h>

#include "render/detail/text_raster.hpp"

namespace cargotwin::render {

namespace {

std::uint8_t to_u8(double v) { return static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L)); }

Rgb8 mix(Rgb8 a, Rgb8 b, double t) {
  return {to_u8(a.r + (b.r - a.r) * t), to_u8(a.g + (b.g - a.g) * t), to_u8(a.b + (b.b - a.b) * t)};
}

// fill the pixels whose 4x4 sample grid falls inside `inside(x, y)` (continuous px coordinates)
template <class Inside>
void fill_shape(Image& img, double x0, double y0, double x1, double y1, Rgb8 c, float alpha, Inside&& inside) {
  const int ix0 = std::max(0, static_cast<int>(std::floor(x0)));
  const int iy0 = std::max(0, static_cast<int>(std::floor(y0)));
  const int ix1 = std::min(img.width - 1, static_cast<int>(std::ceil(x1)));
  const int iy1 = std::min(img.height - 1, static_cast<int>(std::ceil(y1)));
  for (int y = iy0; y <= iy1; ++y)
    for (int x = ix0; x <= ix1; ++x) {
      int n = 0;
      for (int sy = 0; sy < 4; ++sy)
        for (int sx = 0; sx < 4; ++sx) n += inside(x + (sx + 0.5) / 4.0, y + (sy + 0.5) / 4.0) ? 1 : 0;
      if (n) img.blend(x, y, c, alpha * (n / 16.0f));
    }
}

// text with a one-pixel dark drop shadow, for labels over pictures
void shadowed_text(Image& img, double x, double y, const std::string& s, Font f, double px, Rgb8 c) {
  draw_text(img, x + 1, y + 1, s, f, px, {0, 0, 0}, 0.85f);
  draw_text(img, x, y, s, f, px, c);
}

std::string format_time(double t) {
  std::ostringstream os;
  os << "t = " << std::fixed << std::setprecision(t < 100 ? 2 : 1) << t << " s";
  return os.str();
}

}  // namespace

// --- Image -------------------------------------------------------------------------------------

Image::Image(int w, int h, Rgb8 fill) : width(std::max(0, w)), height(std::max(0, h)) {
  rgb.resize(static_cast<size_t>(width) * height * 3);  // zeros: black needs no second pass
  if (fill.r == 0 && fill.g == 0 && fill.b == 0) return;
  for (size_t i = 0; i < rgb.size(); i += 3) {
    rgb[i] = fill.r;
    rgb[i + 1] = fill.g;
    rgb[i + 2] = fill.b;
  }
}

Rgb8 Image::pixel(int x, int y) const {
  const size_t i = (static_cast<size_t>(y) * width + x) * 3;
  return {rgb[i], rgb[i + 1], rgb[i + 2]};
}

void Image::set(int x, int y, Rgb8 c) {
  if (!contains(x, y)) return;
  const size_t i = (static_cast<size_t>(y) * width + x) * 3;
  rgb[i] = c.r;
  rgb[i + 1] = c.g;
  rgb[i + 2] = c.b;
}

void Image::blend(int x, int y, Rgb8 c, float a) {
  if (!contains(x, y) || a <= 0) return;
  if (a >= 1) return set(x, y, c);
  const size_t i = (static_cast<size_t>(y) * width + x) * 3;
  // integer blend with a rounded 8-bit weight: cheap and exactly repeatable
  const int w = static_cast<int>(a * 256.0f + 0.5f);
  rgb[i] = static_cast<std::uint8_t>((rgb[i] * (256 - w) + c.r * w + 128) >> 8);
  rgb[i + 1] = static_cast<std::uint8_t>((rgb[i + 1] * (256 - w) + c.g * w + 128) >> 8);
  rgb[i + 2] = static_cast<std::uint8_t>((rgb[i + 2] * (256 - w) + c.b * w + 128) >> 8);
}

// --- files -------------------------------------------------------------------------------------

// libpng with zlib at level 1 and the "up" filter on every row. stb_image_write (used before) tries
// all five filters per row and deflates with its own small matcher: 19 images/s at 1280x720. For
// rendered pictures (large flat areas, smooth gradients) zlib's fastest level with one fixed
// filter is several times faster and the files stay about as small. The pixels are the same;
// only the compressed bytes differ. Same image, same bytes (zlib and libpng are deterministic).
std::vector<std::uint8_t> encode_png(const Image& img) {
  std::vector<std::uint8_t> out;
  if (img.empty()) return out;
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  if (!png) return out;
  png_infop info = png_create_info_struct(png);
  if (!info) {
    png_destroy_write_struct(&png, nullptr);
    return out;
  }
  // libpng reports errors by longjmp: nothing with a destructor may be made between here and the
  // end of the writing below except `out`, which lives outside
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    out.clear();
    return out;
  }
  png_set_write_fn(
      png, &out,
      [](png_structp p, png_bytep data, png_size_t n) {
        auto* v = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(p));
        v->insert(v->end(), data, data + n);
      },
      [](png_structp) {});
  png_set_IHDR(png, info, static_cast<png_uint_32>(img.width), static_cast<png_uint_32>(img.height), 8, PNG_COLOR_TYPE_RGB,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_set_compression_level(png, 1);
  png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_UP);
  out.reserve(static_cast<size_t>(img.width) * img.height / 4);
  png_write_info(png, info);
  for (int y = 0; y < img.height; ++y)
    png_write_row(png, const_cast<png_bytep>(&img.rgb[static_cast<size_t>(y) * img.width * 3]));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return out;
}

std::vector<std::uint8_t> encode_jpeg(const Image& img, int quality) {
  std::vector<std::uint8_t> out;
  if (img.empty()) return out;
  auto sink = [](void* ctx, void* data, int size) {
    auto* v = static_cast<std::vector<std::uint8_t>*>(ctx);
    const auto* p = static_cast<const std::uint8_t*>(data);
    v->insert(v->end(), p, p + size);
  };
  stbi_write_jpg_to_func(sink, &out, img.width, img.height, 3, img.rgb.data(), std::clamp(quality, 1, 100));
  return out;
}

bool write_png(const Image& img, const std::string& path, std::string* error) {
  auto fail = [&](const std::string& why) {
    if (error) *error = why;
    return false;
  };
  if (img.empty()) return fail("cannot write '" + path + "': the image is empty");
  const std::vector<std::uint8_t> png = encode_png(img);
  if (png.empty()) return fail("cannot write '" + path + "': PNG encoding failed");
  // write next to the target, then rename: readers never see half a file
  const std::string tmp = path + ".tmp" + std::to_string(::getpid());
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) return fail("cannot write '" + path + "': " + std::strerror(errno));
    out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
    if (!out) {
      std::remove(tmp.c_str());
      return fail("cannot write '" + path + "': write failed (disk full?)");
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    return fail("cannot rename '" + tmp + "' to '" + path + "': " + why);
  }
  return true;
}

// --- resampling --------------------------------------------------------------------------------

namespace {
// for each destination index, the source indices and weights of a box filter
struct Tap {
  int src;
  double w;
};
std::vector<std::vector<Tap>> box_taps(int src_n, int dst_n) {
  std::vector<std::vector<Tap>> taps(dst_n);
  const double step = static_cast<double>(src_n) / dst_n;
  for (int i = 0; i < dst_n; ++i) {
    const double a = i * step, b = std::max(a + 1e-9, (i + 1) * step);
    double sum = 0;
    for (int s = static_cast<int>(std::floor(a)); s < b && s < src_n; ++s) {
      const double w = std::min<double>(b, s + 1) - std::max<double>(a, s);
      if (w > 0) {
        taps[i].push_back({s, w});
        sum += w;
      }
    }
    if (taps[i].empty()) taps[i].push_back({std::min(src_n - 1, static_cast<int>(a)), sum = 1});
    for (auto& t : taps[i]) t.w /= sum;
  }
  return taps;
}
}  // namespace

// separable: rows first into doubles, then columns, each output the area-weighted mean of the
// source pixels it covers
Image resize(const Image& img, int w, int h) {
  if (img.empty() || w <= 0 || h <= 0) return {};
  if (w == img.width && h == img.height) return img;
  const auto tx = box_taps(img.width, w), ty = box_taps(img.height, h);
  // horizontal pass into doubles, then vertical pass with rounding
  std::vector<double> mid(static_cast<size_t>(img.height) * w * 3, 0.0);
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < w; ++x)
      for (const Tap& t : tx[x])
        for (int k = 0; k < 3; ++k)
          mid[(static_cast<size_t>(y) * w + x) * 3 + k] +=
              t.w * img.rgb[(static_cast<size_t>(y) * img.width + t.src) * 3 + k];
  Image out(w, h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < 3; ++k) {
        double v = 0;
        for (const Tap& t : ty[y]) v += t.w * mid[(static_cast<size_t>(t.src) * w + x) * 3 + k];
        out.rgb[(static_cast<size_t>(y) * w + x) * 3 + k] = to_u8(v);
      }
  return out;
}

Image thumbnail(const Image& img, int max_w, int max_h) {
  if (img.empty() || max_w <= 0 || max_h <= 0) return {};
  const double s = std::min({1.0, static_cast<double>(max_w) / img.width, static_cast<double>(max_h) / img.height});
  return resize(img, std::max(1, static_cast<int>(std::lround(img.width * s))),
                std::max(1, static_cast<int>(std::lround(img.height * s))));
}

Image crop(const Image& img, int x, int y, int w, int h) {
  const int x0 = std::clamp(x, 0, img.width), y0 = std::clamp(y, 0, img.height);
  const int x1 = std::clamp(x + w, 0, img.width), y1 = std::clamp(y + h, 0, img.height);
  Image out(x1 - x0, y1 - y0);
  for (int r = 0; r < out.height; ++r)
    std::memcpy(&out.rgb[static_cast<size_t>(r) * out.width * 3],
                &img.rgb[(static_cast<size_t>(y0 + r) * img.width + x0) * 3], static_cast<size_t>(out.width) * 3);
  return out;
}

void paste(Image& dst, const Image& src, int x, int y) {
  for (int r = 0; r < src.height; ++r)
    for (int c = 0; c < src.width; ++c) dst.set(x + c, y + r, src.pixel(c, r));
}

// --- drawing -----------------------------------------------------------------------------------

void fill_rect(Image& img, int x, int y, int w, int h, Rgb8 c, float alpha) {
  const int x0 = std::max(0, x), y0 = std::max(0, y);
  const int x1 = std::min(img.width, x + w), y1 = std::min(img.height, y + h);
  if (alpha <= 0 || x0 >= x1 || y0 >= y1) return;
  // the same integer blend as Image::blend, with the weight worked out once (HUD panels are big)
  const int wt = alpha >= 1 ? 256 : static_cast<int>(alpha * 256.0f + 0.5f);
  const int cr = c.r * wt + 128, cg = c.g * wt + 128, cb = c.b * wt + 128, keep = 256 - wt;
  for (int r = y0; r < y1; ++r) {
    std::uint8_t* p = &img.rgb[(static_cast<size_t>(r) * img.width + x0) * 3];
    for (int q = x0; q < x1; ++q, p += 3) {
      p[0] = static_cast<std::uint8_t>((p[0] * keep + cr) >> 8);
      p[1] = static_cast<std::uint8_t>((p[1] * keep + cg) >> 8);
      p[2] = static_cast<std::uint8_t>((p[2] * keep + cb) >> 8);
    }
  }
}

void stroke_rect(Image& img, int x, int y, int w, int h, Rgb8 c, float alpha) {
  if (w <= 0 || h <= 0) return;
  fill_rect(img, x, y, w, 1, c, alpha);
  if (h > 1) fill_rect(img, x, y + h - 1, w, 1, c, alpha);
  if (h > 2) {
    fill_rect(img, x, y + 1, 1, h - 2, c, alpha);
    if (w > 1) fill_rect(img, x + w - 1, y + 1, 1, h - 2, c, alpha);
  }
}

void draw_line(Image& img, double x0, double y0, double x1, double y1, Rgb8 c, double width, float alpha) {
  const double r = std::max(0.25, width * 0.5);
  const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy;
  const int bx0 = std::max(0, static_cast<int>(std::floor(std::min(x0, x1) - r - 1)));
  const int by0 = std::max(0, static_cast<int>(std::floor(std::min(y0, y1) - r - 1)));
  const int bx1 = std::min(img.width - 1, static_cast<int>(std::ceil(std::max(x0, x1) + r + 1)));
  const int by1 = std::min(img.height - 1, static_cast<int>(std::ceil(std::max(y0, y1) + r + 1)));
  for (int y = by0; y <= by1; ++y)
    for (int x = bx0; x <= bx1; ++x) {
      // distance from the pixel centre to the segment; coverage falls off over one pixel
      const double px = x + 0.5 - x0, py = y + 0.5 - y0;
      const double t = len2 > 0 ? std::clamp((px * dx + py * dy) / len2, 0.0, 1.0) : 0.0;
      const double ex = px - t * dx, ey = py - t * dy;
      const double cov = std::clamp(r + 0.5 - std::sqrt(ex * ex + ey * ey), 0.0, 1.0);
      if (cov > 0) img.blend(x, y, c, alpha * static_cast<float>(cov));
    }
}

void draw_polyline(Image& img, const std::vector<Point2>& pts, Rgb8 c, double width, const std::vector<Rgb8>& colors) {
  const bool per_point = colors.size() == pts.size();
  for (size_t i = 0; i + 1 < pts.size(); ++i) {
    const Rgb8 ci = per_point ? mix(colors[i], colors[i + 1], 0.5) : c;
    draw_line(img, pts[i].x, pts[i].y, pts[i + 1].x, pts[i + 1].y, ci, width);
  }
  if (pts.size() == 1) draw_line(img, pts[0].x, pts[0].y, pts[0].x, pts[0].y, per_point ? colors[0] : c, width);
}

// every shape as an inside test, filled with 4 x 4 samples per pixel; the outline is the same
// shape a little larger in near-black, drawn first
void draw_marker(Image& img, double x, double y, Marker m, double size, Rgb8 c) {
  auto shape = [&](double r, Rgb8 col) {
    auto inside = [&](double px, double py) {
      const double u = px - x, v = py - y;
      switch (m) {
        case Marker::circle: return u * u + v * v <= r * r;
        case Marker::square: return std::abs(u) <= r * 0.85 && std::abs(v) <= r * 0.85;
        case Marker::diamond: return std::abs(u) + std::abs(v) <= r;
        case Marker::triangle:  // pointing up, centred on its centroid
          return v <= r * 0.5 && v >= -r && std::abs(u) <= (v + r) * 0.577;
        case Marker::cross: {
          const double t = r * 0.3;
          return (std::abs(u - v) <= t * 1.414 || std::abs(u + v) <= t * 1.414) && std::abs(u) <= r * 0.8 &&
                 std::abs(v) <= r * 0.8;
        }
      }
      return false;
    };
    fill_shape(img, x - r - 1, y - r - 1, x + r + 1, y + r + 1, col, 1.0f, inside);
  };
  shape(size * 0.5 + 1.2, {20, 20, 20});  // outline
  shape(size * 0.5, c);
}

Rgb8 ramp_color(double f) {
  // viridis-like control points
  static const Rgb8 pts[] = {{68, 1, 84}, {59, 82, 139}, {33, 145, 140}, {94, 201, 98}, {253, 231, 37}};
  f = std::clamp(std::isfinite(f) ? f : 0.0, 0.0, 1.0) * 4.0;
  const int i = std::min(3, static_cast<int>(f));
  return mix(pts[i], pts[i + 1], f - i);
}

// --- composites --------------------------------------------------------------------------------

Image contact_sheet(const std::vector<SheetItem>& items, int columns, int thumb_w, const std::string& title) {
  if (items.empty() || columns <= 0 || thumb_w <= 0) return {};
  // cell size from the first item's aspect ratio; every thumbnail fits its cell
  const Image& first = items.front().image;
  const double aspect = first.empty() ? 0.75 : static_cast<double>(first.height) / first.width;
  const int thumb_h = std::max(1, static_cast<int>(std::lround(thumb_w * aspect)));
  // layout in px: 12 around and between cells, 40 under each thumbnail for its two lines
  const int pad = 12, caption_h = 40, title_h = title.empty() ? 0 : 36;
  const int cols = std::min<int>(columns, static_cast<int>(items.size()));
  const int rows = static_cast<int>((items.size() + cols - 1) / cols);
  const int cell_w = thumb_w + pad, cell_h = thumb_h + caption_h + pad;
  Image sheet(pad + cols * cell_w, pad + title_h + rows * cell_h, {24, 26, 30});
  if (title_h) shadowed_text(sheet, pad, pad + 20, title, Font::sans_bold, 20, {235, 235, 235});
  for (size_t i = 0; i < items.size(); ++i) {
    const int cx = pad + static_cast<int>(i % cols) * cell_w;
    const int cy = pad + title_h + static_cast<int>(i / cols) * cell_h;
    fill_rect(sheet, cx, cy, thumb_w, thumb_h, {8, 8, 10});
    const Image th = thumbnail(items[i].image, thumb_w, thumb_h);
    paste(sheet, th, cx + (thumb_w - th.width) / 2, cy + (thumb_h - th.height) / 2);
    stroke_rect(sheet, cx - 1, cy - 1, thumb_w + 2, thumb_h + 2, {70, 74, 80});
    draw_text(sheet, cx, cy + thumb_h + 16, format_time(items[i].t), Font::mono, 13, {250, 210, 90});
    const std::string cap = detail::fit_text(items[i].caption, Font::sans, 13, thumb_w);
    draw_text(sheet, cx, cy + thumb_h + 33, cap, Font::sans, 13, {220, 222, 226});
  }
  return sheet;
}

Image trajectory_plot(const Image& plan, const PlanTransform& tf, const std::vector<TrackPoint>& path,
                      const std::vector<PlotMarker>& markers) {
  Image out = plan;
  if (out.empty()) return out;
  const double s = std::max(0.6, out.height / 720.0);
  // the path, coloured by time from its first to its last point
  double t0 = 0, t1 = 0;
  if (!path.empty()) {
    t0 = path.front().t;
    t1 = path.back().t;
    std::vector<Point2> pts;
    std::vector<Rgb8> cols;
    for (const TrackPoint& p : path) {
      pts.push_back(tf.to_px(p.x_m, p.y_m));
      cols.push_back(ramp_color(t1 > t0 ? (p.t - t0) / (t1 - t0) : 0.0));
    }
    draw_polyline(out, pts, {255, 255, 255}, 3.0 * s, cols);
    const Point2 a = pts.front(), b = pts.back();
    draw_marker(out, a.x, a.y, Marker::circle, 9 * s, cols.front());
    draw_marker(out, b.x, b.y, Marker::square, 9 * s, cols.back());
  }
  // event markers with their labels
  for (const PlotMarker& m : markers) {
    const Point2 p = tf.to_px(m.x_m, m.y_m);
    draw_marker(out, p.x, p.y, m.shape, 12 * s, m.color);
    if (!m.label.empty()) shadowed_text(out, p.x + 9 * s, p.y - 6 * s, m.label, Font::sans, 13 * s, {255, 255, 255});
  }
  // colour bar with the time range
  if (!path.empty()) {
    const int bw = static_cast<int>(180 * s), bh = static_cast<int>(10 * s);
    const int bx = static_cast<int>(12 * s), by = out.height - static_cast<int>(30 * s);
    fill_rect(out, bx - 6, by - static_cast<int>(20 * s), bw + 12, bh + static_cast<int>(28 * s), {0, 0, 0}, 0.55f);
    for (int i = 0; i < bw; ++i) fill_rect(out, bx + i, by, 1, bh, ramp_color(static_cast<double>(i) / (bw - 1)));
    std::ostringstream a, b;
    a << std::fixed << std::setprecision(1) << t0 << " s";
    b << std::fixed << std::setprecision(1) << t1 << " s";
    draw_text(out, bx, by - 5 * s, a.str(), Font::mono, 12 * s, {235, 235, 235});
    draw_text(out, bx + bw - text_width(b.str(), Font::mono, 12 * s), by - 5 * s, b.str(), Font::mono, 12 * s,
              {235, 235, 235});
  }
  return out;
}

}  // namespace cargotwin::render
