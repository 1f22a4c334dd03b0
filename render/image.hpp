#pragma once
// RGB8 images on the CPU: PNG output, resampling, 2D drawing (rectangles, anti-aliased lines,
// markers, text), contact sheets and trajectory plots over a top plan.
//
// Pixels: 3 bytes per pixel (r, g, b), rows top first, no padding. Coordinates for drawing are
// continuous pixel units with (0, 0) the top-left corner of the top-left pixel (its centre is at
// (0.5, 0.5)). Everything here is plain single-threaded CPU code: the same input gives the same
// bytes, and PNG encoding is deterministic (same pixels -> same file).
#include <cstdint>
#include <string>
#include <vector>

namespace cargotwin::render {

struct Rgb8 {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb8&) const = default;
};

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // width * height * 3

  Image() = default;
  Image(int w, int h, Rgb8 fill = {});
  bool empty() const { return width <= 0 || height <= 0; }
  bool contains(int x, int y) const { return x >= 0 && y >= 0 && x < width && y < height; }
  Rgb8 pixel(int x, int y) const;  // x, y must be inside
  void set(int x, int y, Rgb8 c);  // ignored outside
  // c over the pixel with opacity a in [0, 1]; ignored outside
  void blend(int x, int y, Rgb8 c, float a);
  bool operator==(const Image&) const = default;
};

// --- files -------------------------------------------------------------------------------------
// PNG bytes of the image (zlib level 8, fixed filters: deterministic). Empty on an empty image.
std::vector<std::uint8_t> encode_png(const Image& img);
// JPEG bytes of the image at quality 1..100 (clamped): small frames for a live view. Empty on an empty image.
std::vector<std::uint8_t> encode_jpeg(const Image& img, int quality = 80);
// writes PNG through a temporary file in the same folder, renamed into place; false with a reason
// in *error (e.g. "cannot write 'x.png': No such file or directory") when it fails.
bool write_png(const Image& img, const std::string& path, std::string* error = nullptr);

// --- resampling --------------------------------------------------------------------------------
// box-filter (area average) resample to exactly w x h; good for downscaling
Image resize(const Image& img, int w, int h);
// the largest size that fits max_w x max_h keeping the aspect ratio (never upscales)
Image thumbnail(const Image& img, int max_w, int max_h);
// a copy of the w x h rectangle at (x, y), clipped to the image
Image crop(const Image& img, int x, int y, int w, int h);
// src drawn with its top-left corner at (x, y), clipped
void paste(Image& dst, const Image& src, int x, int y);

// --- drawing -----------------------------------------------------------------------------------
void fill_rect(Image& img, int x, int y, int w, int h, Rgb8 c, float alpha = 1.0f);
void stroke_rect(Image& img, int x, int y, int w, int h, Rgb8 c, float alpha = 1.0f);
// anti-aliased segment of the given width (px) with round caps
void draw_line(Image& img, double x0, double y0, double x1, double y1, Rgb8 c, double width = 1.5,
               float alpha = 1.0f);

struct Point2 {
  double x = 0, y = 0;
};
// a polyline; colors either empty (all `c`), or one per point (segment i uses the mean of i, i+1)
void draw_polyline(Image& img, const std::vector<Point2>& pts, Rgb8 c, double width = 2.0,
                   const std::vector<Rgb8>& colors = {});

enum class Marker { circle, square, diamond, triangle, cross };
// a filled marker centred at (x, y), size = its diameter in px, with a thin dark outline
void draw_marker(Image& img, double x, double y, Marker m, double size, Rgb8 c);

enum class Font { sans, sans_bold, mono };
// text with its baseline at y and its left edge at x; px = the font's pixel height.
// Returns the advance width. Draws nothing (returns 0) when the font file is missing.
double draw_text(Image& img, double x, double y, const std::string& utf8, Font f, double px, Rgb8 c,
                 float alpha = 1.0f);
double text_width(const std::string& utf8, Font f, double px);

// a colour along a perceptual ramp (dark blue -> teal -> yellow), f in [0, 1] (clamped)
Rgb8 ramp_color(double f);

// --- composites --------------------------------------------------------------------------------
struct SheetItem {
  Image image;
  double t = 0;          // simulated time, s (printed as "t = 12.3 s")
  std::string caption;   // one line under the time; cut with "..." to fit
};
// a grid of thumbnails (thumb_w wide, aspect kept), `columns` per row, time and caption under
// each, on a dark background; title (if any) on top. Empty items give an empty image.
Image contact_sheet(const std::vector<SheetItem>& items, int columns = 4, int thumb_w = 320,
                    const std::string& title = "");

// hold frame (metres, x right, y down) -> image pixels of a top plan (see render::plan_transform)
struct PlanTransform {
  double px_per_m = 100;
  double x0 = 0, y0 = 0;  // pixel position of the hold origin
  Point2 to_px(double x_m, double y_m) const { return {x0 + x_m * px_per_m, y0 + y_m * px_per_m}; }
};

struct TrackPoint {
  double x_m = 0, y_m = 0, t = 0;
};
struct PlotMarker {
  double x_m = 0, y_m = 0;
  std::string label;  // drawn next to the marker (may be empty)
  Rgb8 color{230, 60, 50};
  Marker shape = Marker::circle;
};
// the plan with the path coloured by time (ramp_color from first to last t), the markers, and a
// colour bar with the time range in the bottom-left corner
Image trajectory_plot(const Image& plan, const PlanTransform& tf, const std::vector<TrackPoint>& path,
                      const std::vector<PlotMarker>& markers);

}  // namespace cargotwin::render
