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
#include <unordered_map>

#include "render/detail/text_raster.hpp"
#include "render/image.hpp"

namespace cargotwin::render {
namespace {

constexpr int kSubpixels = 4;  // horizontal glyph positions per pixel

struct LoadedFont {
  std::vector<unsigned char> data;  // the .ttf bytes; stbtt_fontinfo points into them
  stbtt_fontinfo info{};
  bool ok = false;
  // stb_truetype's answers kept (they never change): the glyph of a code point, its advance, and
  // the kerning of a pair. The kerning is the costly one: DejaVu's comes from GPOS tables, which
  // stb_truetype walks for every pair of every line (most of the HUD's time, every frame).
  std::unordered_map<int, int> glyph_of;
  std::unordered_map<int, int> advance_of;
  std::unordered_map<std::uint64_t, int> kern_of;
  int glyph(int codepoint) {
    if (glyph_of.size() > 200000) glyph_of.clear();
    auto [it, fresh] = glyph_of.try_emplace(codepoint, 0);
    if (fresh) it->second = stbtt_FindGlyphIndex(&info, codepoint);
    return it->second;
  }
  int advance(int gi) {
    auto [it, fresh] = advance_of.try_emplace(gi, 0);
    if (fresh) {
      int lsb = 0;
      stbtt_GetGlyphHMetrics(&info, gi, &it->second, &lsb);
    }
    return it->second;
  }
  int kern(int g1, int g2) {
    const std::uint64_t k = (static_cast<std::uint64_t>(static_cast<std::uint32_t>(g1)) << 32) | static_cast<std::uint32_t>(g2);
    if (kern_of.size() > 200000) kern_of.clear();  // bounded, like the glyph cache
    auto [it, fresh] = kern_of.try_emplace(k, 0);
    if (fresh) it->second = stbtt_GetGlyphKernAdvance(&info, g1, g2);
    return it->second;
  }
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
  // (shared: a line being drawn keeps its glyphs while the lock is released and the cache cleared)
  std::map<std::tuple<Font, int, int, int>, std::shared_ptr<const Glyph>> glyphs;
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
LoadedFont& font_locked(Font f) {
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

const std::shared_ptr<const Glyph>& glyph_locked(Font f, const LoadedFont& lf, float scale, int size_key, int gi, int sub) {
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
  return s.glyphs.emplace(key, std::make_shared<const Glyph>(std::move(g))).first->second;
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
  LoadedFont& lf = font_locked(f);
  if (!lf.ok || text.empty() || px <= 0) return 0;
  const float scale = stbtt_ScaleForPixelHeight(&lf.info, static_cast<float>(px));
  const int size_key = static_cast<int>(std::lround(px * 64));
  double pen = x;
  int prev = -1;
  for (size_t i = 0; i < text.size();) {
    const int gi = lf.glyph(next_codepoint(text, i));
    if (prev >= 0) pen += scale * lf.kern(prev, gi);
    // split the pen into a whole pixel and a quarter-pixel shift
    double whole = std::floor(pen);
    int sub = static_cast<int>(std::lround((pen - whole) * kSubpixels));
    if (sub == kSubpixels) {
      whole += 1;
      sub = 0;
    }
    const std::shared_ptr<const Glyph>& g = glyph_locked(f, lf, scale, size_key, gi, sub);
    if (g->w > 0) emit(g, static_cast<int>(whole) + g->x0, baseline + g->y0);
    pen += scale * lf.advance(gi);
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
  layout_locked(utf8, f, px, pad, baseline, [&](const std::shared_ptr<const Glyph>& gp, int left, int top) {
    const Glyph& g = *gp;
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
  // the glyphs are placed under the lock and blended after it (threads drawing HUDs at once
  // then wait for each other only while lines are laid out)
  struct Placed {
    std::shared_ptr<const Glyph> g;
    int left, top;
  };
  thread_local std::vector<Placed> line;
  line.clear();
  double adv = 0;
  {
    std::lock_guard lock(state().mu);
    const int baseline = static_cast<int>(std::lround(y));
    adv = layout_locked(utf8, f, px, x, baseline, [&](const std::shared_ptr<const Glyph>& g, int left, int top) {
      line.push_back({g, left, top});
    });
  }
  // Image::blend's weight of each coverage value, worked out once per line (the same arithmetic:
  // 0 leaves the pixel, 256 sets it)
  int weight[256];
  for (int v = 0; v < 256; ++v) {
    const float a = alpha * (static_cast<std::uint8_t>(v) / 255.0f);
    weight[v] = !(a > 0) || v == 0 ? 0 : a >= 1 ? 256 : static_cast<int>(a * 256.0f + 0.5f);
  }
  for (const Placed& p : line) {
    const Glyph& g = *p.g;
    for (int gy = 0; gy < g.h; ++gy) {
      const int py = p.top + gy;
      if (py < 0 || py >= img.height) continue;
      for (int gx = 0; gx < g.w; ++gx) {
        const int wt = weight[g.bitmap[static_cast<size_t>(gy) * g.w + gx]];
        const int qx = p.left + gx;
        if (wt == 0 || qx < 0 || qx >= img.width) continue;
        std::uint8_t* d = &img.rgb[(static_cast<size_t>(py) * img.width + qx) * 3];
        if (wt == 256) {
          d[0] = c.r, d[1] = c.g, d[2] = c.b;
          continue;
        }
        d[0] = static_cast<std::uint8_t>((d[0] * (256 - wt) + c.r * wt + 128) >> 8);
        d[1] = static_cast<std::uint8_t>((d[1] * (256 - wt) + c.g * wt + 128) >> 8);
        d[2] = static_cast<std::uint8_t>((d[2] * (256 - wt) + c.b * wt + 128) >> 8);
      }
    }
  }
  line.clear();
  return adv;
}

double text_width(const std::string& utf8, Font f, double px) {
  std::lock_guard lock(state().mu);
  return layout_locked(utf8, f, px, 0.0, 0, [](const std::shared_ptr<const Glyph>&, int, int) {});
}

}  // namespace cargotwin::render
