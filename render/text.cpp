// Text with stb_truetype: font loading, a glyph cache, drawing into RGB images and into 8-bit
// coverage bitmaps (for label textures). Glyphs are placed at quarter-pixel horizontal offsets
// and kerned, so runs of text keep even spacing at small sizes.
#include <stb_truetype.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <tuple>

#include "render/detail/text_raster.hpp"
#include "render/image.hpp"

namespace cargotwin::render {
namespace {

constexpr int kSubpixels = 4;  // horizontal glyph positions per pixel

struct LoadedFont {
  std::vector<unsigned char> data;  // the .ttf bytes; stbtt_fontinfo points into them
  stbtt_fontinfo info{};
  bool ok = false;
};

struct Glyph {
  int x0 = 0, y0 = 0, w = 0, h = 0;  // bitmap box relative to the pen on the baseline
  std::vector<std::uint8_t> bitmap;
};

// everything mutable about text lives here, behind one mutex
struct TextState {
  std::mutex mu;
  std::map<Font, std::unique_ptr<LoadedFont>> fonts;
  // key: font, size in 1/64 px, glyph index, subpixel offset
  std::map<std::tuple<Font, int, int, int>, Glyph> glyphs;
};

TextState& state() {
  static TextState s;
  return s;
}

const char* file_name(Font f) {
  switch (f) {
    case Font::sans: return "DejaVuSans.ttf";
    case Font::sans_bold: return "DejaVuSans-Bold.ttf";
    case Font::mono: return "DejaVuSansMono.ttf";
  }
  return "DejaVuSans.ttf";
}

// the loaded font (ok == false when its file is missing); caller holds the mutex
const LoadedFont& font_locked(Font f) {
  auto& s = state();
  auto it = s.fonts.find(f);
  if (it != s.fonts.end()) return *it->second;
  auto lf = std::make_unique<LoadedFont>();
  std::ifstream in(detail::font_dir() + "/" + file_name(f), std::ios::binary);
  if (in) {
    lf->data.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    const int off = stbtt_GetFontOffsetForIndex(lf->data.data(), 0);
    lf->ok = off >= 0 && stbtt_InitFont(&lf->info, lf->data.data(), off) != 0;
  }
  return *s.fonts.emplace(f, std::move(lf)).first->second;
}

const Glyph& glyph_locked(Font f, const LoadedFont& lf, float scale, int size_key, int gi, int sub) {
  auto& s = state();
  const auto key = std::make_tuple(f, size_key, gi, sub);
  auto it = s.glyphs.find(key);
  if (it != s.glyphs.end()) return it->second;
  // bounded cache: a long run with many sizes starts over rather than growing without end
  if (s.glyphs.size() > 20000) s.glyphs.clear();
  Glyph g;
  const float shift = static_cast<float>(sub) / kSubpixels;
  int x1 = 0, y1 = 0;
  stbtt_GetGlyphBitmapBoxSubpixel(&lf.info, gi, scale, scale, shift, 0.f, &g.x0, &g.y0, &x1, &y1);
  g.w = std::max(0, x1 - g.x0);
  g.h = std::max(0, y1 - g.y0);
  g.bitmap.assign(static_cast<size_t>(g.w) * g.h, 0);
  if (g.w > 0 && g.h > 0)
    stbtt_MakeGlyphBitmapSubpixel(&lf.info, g.bitmap.data(), g.w, g.h, g.w, scale, scale, shift, 0.f, gi);
  return s.glyphs.emplace(key, std::move(g)).first->second;
}

// next code point of a UTF-8 string (invalid bytes come out as U+FFFD)
int next_codepoint(const std::string& s, size_t& i) {
  const auto c = static_cast<unsigned char>(s[i++]);
  if (c < 0x80) return c;
  int n = (c >= 0xF0) ? 3 : (c >= 0xE0) ? 2 : (c >= 0xC0) ? 1 : -1;
  if (n < 0) return 0xFFFD;
  int cp = c & (0x3F >> n);
  for (int k = 0; k < n; ++k) {
    if (i >= s.size() || (static_cast<unsigned char>(s[i]) & 0xC0) != 0x80) return 0xFFFD;
    cp = (cp << 6) | (static_cast<unsigned char>(s[i++]) & 0x3F);
  }
  return cp;
}

// walk the glyphs of a line: emit(glyph, left px, top px) with the pen starting at x on baseline
// y (integer). Returns the advance. Caller holds the mutex.
template <class Emit>
double layout_locked(const std::string& text, Font f, double px, double x, int baseline, Emit&& emit) {
  const LoadedFont& lf = font_locked(f);
  if (!lf.ok || text.empty() || px <= 0) return 0;
  const float scale = stbtt_ScaleForPixelHeight(&lf.info, static_cast<float>(px));
  const int size_key = static_cast<int>(std::lround(px * 64));
  double pen = x;
  int prev = -1;
  for (size_t i = 0; i < text.size();) {
    const int gi = stbtt_FindGlyphIndex(&lf.info, next_codepoint(text, i));
    if (prev >= 0) pen += scale * stbtt_GetGlyphKernAdvance(&lf.info, prev, gi);
    // split the pen into a whole pixel and a quarter-pixel shift
    double whole = std::floor(pen);
    int sub = static_cast<int>(std::lround((pen - whole) * kSubpixels));
    if (sub == kSubpixels) {
      whole += 1;
      sub = 0;
    }
    const Glyph& g = glyph_locked(f, lf, scale, size_key, gi, sub);
    if (g.w > 0) emit(g, static_cast<int>(whole) + g.x0, baseline + g.y0);
    int adv = 0, lsb = 0;
    stbtt_GetGlyphHMetrics(&lf.info, gi, &adv, &lsb);
    pen += scale * adv;
    prev = gi;
  }
  return pen - x;
}

}  // namespace

namespace detail {

std::string font_dir() {
  const char* env = std::getenv("CARGOTWIN_FONT_DIR");
  return (env && *env) ? std::string(env) : std::string("/usr/share/fonts/truetype/dejavu");
}

bool font_available(Font f) {
  std::lock_guard lock(state().mu);
  return font_locked(f).ok;
}

FontMetrics font_metrics(Font f, double px) {
  std::lock_guard lock(state().mu);
  const LoadedFont& lf = font_locked(f);
  if (!lf.ok) return {px * 0.8, -px * 0.2, 0};
  int asc = 0, desc = 0, gap = 0;
  stbtt_GetFontVMetrics(&lf.info, &asc, &desc, &gap);
  const double scale = stbtt_ScaleForPixelHeight(&lf.info, static_cast<float>(px));
  return {asc * scale, desc * scale, gap * scale};
}

AlphaBitmap rasterize_text(const std::string& utf8, Font f, double px, int pad) {
  const double w = text_width(utf8, f, px);
  if (w <= 0) return {};
  const FontMetrics m = font_metrics(f, px);
  AlphaBitmap bm;
  bm.w = static_cast<int>(std::ceil(w)) + 2 * pad;
  bm.h = static_cast<int>(std::ceil(m.ascent - m.descent)) + 2 * pad;
  bm.a.assign(static_cast<size_t>(bm.w) * bm.h, 0);
  const int baseline = pad + static_cast<int>(std::lround(m.ascent));
  std::lock_guard lock(state().mu);
  layout_locked(utf8, f, px, pad, baseline, [&](const Glyph& g, int left, int top) {
    for (int y = 0; y < g.h; ++y) {
      const int by = top + y;
      if (by < 0 || by >= bm.h) continue;
      for (int x = 0; x < g.w; ++x) {
        const int bx = left + x;
        if (bx < 0 || bx >= bm.w) continue;
        auto& dst = bm.a[static_cast<size_t>(by) * bm.w + bx];
        dst = std::max(dst, g.bitmap[static_cast<size_t>(y) * g.w + x]);
      }
    }
  });
  return bm;
}

std::string fit_text(const std::string& utf8, Font f, double px, double max_w) {
  if (text_width(utf8, f, px) <= max_w) return utf8;
  // the longest prefix of whole code points that fits with "...": a binary search over the
  // code point boundaries (widths grow with the prefix)
  std::vector<size_t> cuts;
  for (size_t i = 0; i < utf8.size(); ++i)
    if ((static_cast<unsigned char>(utf8[i]) & 0xC0) != 0x80) cuts.push_back(i);
  size_t lo = 0, hi = cuts.size();  // prefix ending at cuts[k] for k in [lo, hi)
  while (hi - lo > 1) {
    const size_t mid = (lo + hi) / 2;
    if (text_width(utf8.substr(0, cuts[mid]) + "...", f, px) <= max_w) lo = mid;
    else hi = mid;
  }
  const std::string s = utf8.substr(0, cuts.empty() ? 0 : cuts[lo]) + "...";
  return text_width(s, f, px) <= max_w ? s : "";
}

}  // namespace detail

double draw_text(Image& img, double x, double y, const std::string& utf8, Font f, double px, Rgb8 c,
                 float alpha) {
  std::lock_guard lock(state().mu);
  const int baseline = static_cast<int>(std::lround(y));
  return layout_locked(utf8, f, px, x, baseline, [&](const Glyph& g, int left, int top) {
    for (int gy = 0; gy < g.h; ++gy)
      for (int gx = 0; gx < g.w; ++gx) {
        const std::uint8_t a = g.bitmap[static_cast<size_t>(gy) * g.w + gx];
        if (a) img.blend(left + gx, top + gy, c, alpha * (a / 255.0f));
      }
  });
}

double text_width(const std::string& utf8, Font f, double px) {
  std::lock_guard lock(state().mu);
  return layout_locked(utf8, f, px, 0.0, 0, [](const Glyph&, int, int) {});
}

}  // namespace cargotwin::render
