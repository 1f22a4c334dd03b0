#pragma once
// Private to render/: TrueType text rasterised with stb_truetype from the DejaVu fonts.
// Fonts are loaded once per process (read-only afterwards); glyph bitmaps are cached per
// (font, size, glyph, quarter-pixel offset) behind one mutex, so drawing is thread-safe.
#include <cstdint>
#include <string>
#include <vector>

#include "render/image.hpp"

namespace cargotwin::render::detail {

// the folder the .ttf files are read from: $CARGOTWIN_FONT_DIR, else Debian's DejaVu folder
std::string font_dir();
bool font_available(Font f);

struct FontMetrics {
  double ascent = 0, descent = 0, line_gap = 0;  // px; descent is negative
};
FontMetrics font_metrics(Font f, double px);

// an 8-bit coverage bitmap of a line of text (rows top first) with `pad` empty pixels around it;
// empty (w = h = 0) when the font is missing or the text is empty
struct AlphaBitmap {
  int w = 0, h = 0;
  std::vector<std::uint8_t> a;
};
AlphaBitmap rasterize_text(const std::string& utf8, Font f, double px, int pad);

// utf8 cut to fit max_w px, ending in "..." when cut
std::string fit_text(const std::string& utf8, Font f, double px, double max_w);

}  // namespace cargotwin::render::detail
