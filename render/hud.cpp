// The HUD: a semi-transparent sidebar on the right of the image with the simulated time, the load
// bar, LED and sonar, the robot's task, the slot table and the last messages. Drawn on the CPU
// into the rendered image (deterministic, and independent of the GL backend).
#include <algorithm>
#include <cmath>
#include <iomanip>
#include <sstream>

#include "render/detail/text_raster.hpp"
#include "render/renderer.hpp"

namespace cargotwin::render {
namespace {

std::string fixed(double v, int digits) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(digits) << v;
  return os.str();
}

Rgb8 status_color(sim::SlotStatus s) {
  switch (s) {
    case sim::SlotStatus::free: return {96, 206, 112};
    case sim::SlotStatus::reserved: return {240, 196, 64};
    case sim::SlotStatus::occupied: return {244, 132, 52};
    case sim::SlotStatus::full: return {232, 72, 72};
  }
  return {170, 170, 170};
}

// greedy word wrap into at most max_lines lines of max_w px (the last one cut with "...")
std::vector<std::string> wrap(const std::string& text, Font f, double px, double max_w, size_t max_lines) {
  std::vector<std::string> lines;
  std::istringstream words(text);
  std::string word, line;
  while (words >> word) {
    const std::string next = line.empty() ? word : line + " " + word;
    if (line.empty() || text_width(next, f, px) <= max_w) {
      line = next;
      continue;
    }
    lines.push_back(line);
    line = word;
  }
  if (!line.empty()) lines.push_back(line);
  if (lines.size() > max_lines) {
    std::string rest = lines[max_lines - 1];
    for (size_t i = max_lines; i < lines.size(); ++i) rest += " " + lines[i];
    lines.resize(max_lines);
    lines.back() = rest;
  }
  for (auto& l : lines) l = detail::fit_text(l, f, px, max_w);
  return lines;
}

}  // namespace

int hud_sidebar_width(int width, int height) {
  // 27 % of the width, but at least what keeps small pictures readable (and at most half)
  const int want = std::max(static_cast<int>(std::lround(width * 0.27)), static_cast<int>(std::lround(height * 0.48)));
  return std::min(want, width / 2);
}

void draw_hud(Image& img, const sim::Hud& hud) {
  if (img.empty()) return;
  const int sw = hud_sidebar_width(img.width, img.height);
  // one scale for fonts and spacing: 1 at 1280 x 720
  const double s = std::max(0.6, std::min(img.height / 720.0, sw / 346.0));
  const double px_big = std::max(9.0, 20 * s), px = std::max(8.0, 14 * s), px_small = std::max(7.0, 12 * s);
  const int m = std::max(4, static_cast<int>(std::lround(10 * s)));
  const int panel_x = img.width - sw + m / 2, panel_w = sw - m;
  const int panel_y = m / 2, panel_h = img.height - m;
  fill_rect(img, panel_x, panel_y, panel_w, panel_h, {8, 10, 14}, 0.66f);
  stroke_rect(img, panel_x, panel_y, panel_w, panel_h, {120, 128, 140}, 0.5f);

  const double x = panel_x + m, iw = panel_w - 2 * m;
  const double lh = px * 1.45;  // line height
  double y = panel_y + m + px_big;
  const Rgb8 white{236, 238, 242}, dim{160, 166, 176}, accent{250, 210, 90};
  auto separator = [&] {
    y += lh * 0.35;
    fill_rect(img, static_cast<int>(x), static_cast<int>(y), static_cast<int>(iw), 1, {120, 128, 140}, 0.6f);
    y += lh * 0.65 + px * 0.2;
  };

  // time and scenario
  draw_text(img, x, y, "t " + fixed(hud.t, 2) + " s", Font::mono, px_big, accent);
  if (!hud.scenario.empty()) {
    const std::string name = detail::fit_text(hud.scenario, Font::sans_bold, px, iw * 0.5);
    draw_text(img, x + iw - text_width(name, Font::sans_bold, px), y, name, Font::sans_bold, px, white);
  }
  y += lh * 1.2;

  // load bar: green below 80 %, amber up to the limit, red over it
  const double frac = hud.max_load_kg > 0 ? hud.load_kg / hud.max_load_kg : 0.0;
  draw_text(img, x, y, "Load", Font::sans, px, dim);
  const std::string load = fixed(hud.load_kg, 1) + " / " + fixed(hud.max_load_kg, 0) + " kg";
  draw_text(img, x + iw - text_width(load, Font::mono, px), y, load, Font::mono, px, white);
  y += px * 0.5;
  const int bar_h = std::max(4, static_cast<int>(std::lround(10 * s)));
  const Rgb8 bar_c = frac < 0.8 ? Rgb8{86, 196, 104} : frac <= 1.0 ? Rgb8{240, 180, 60} : Rgb8{230, 70, 60};
  fill_rect(img, static_cast<int>(x), static_cast<int>(y), static_cast<int>(iw), bar_h, {50, 54, 60}, 0.9f);
  fill_rect(img, static_cast<int>(x), static_cast<int>(y), static_cast<int>(iw * std::clamp(frac, 0.0, 1.0)), bar_h,
            bar_c);
  stroke_rect(img, static_cast<int>(x), static_cast<int>(y), static_cast<int>(iw), bar_h, {150, 156, 166}, 0.7f);
  y += bar_h + lh;

  // LED and sonar on one line
  const double r = px * 0.42;
  draw_marker(img, x + r, y - px * 0.35, Marker::circle, 2 * r, hud.led_on ? Rgb8{255, 86, 40} : Rgb8{70, 72, 76});
  draw_text(img, x + 2 * r + px * 0.4, y, hud.led_on ? "LED on" : "LED off", Font::sans, px,
            hud.led_on ? Rgb8{255, 150, 110} : dim);
  const bool near = hud.sonar_valid && hud.sonar_cm < hud.dfree_cm;
  const std::string sonar = hud.sonar_valid ? "sonar " + fixed(hud.sonar_cm, 1) + " cm" : "sonar --";
  draw_text(img, x + iw - text_width(sonar, Font::mono, px), y, sonar, Font::mono, px,
            near ? Rgb8{255, 120, 90} : white);
  y += lh;
  const std::string dfree = "DFREE " + fixed(hud.dfree_cm, 0) + " cm";
  draw_text(img, x + iw - text_width(dfree, Font::mono, px_small), y, dfree, Font::mono, px_small, dim);
  y += lh * 0.9;

  // the robot's task, wrapped on two lines
  draw_text(img, x, y, "Robot", Font::sans, px, dim);
  y += lh;
  for (const std::string& l : wrap(hud.robot_task.empty() ? "idle" : hud.robot_task, Font::sans, px, iw, 2)) {
    draw_text(img, x, y, l, Font::sans, px, white);
    y += lh;
  }
  separator();

  // slot table: name, status (coloured), PID, weight
  const double c_status = x + iw * 0.30, c_pid = x + iw * 0.68;
  draw_text(img, x, y, "Slot", Font::sans_bold, px, dim);
  draw_text(img, c_status, y, "Status", Font::sans_bold, px, dim);
  draw_text(img, c_pid, y, "PID", Font::sans_bold, px, dim);
  draw_text(img, x + iw - text_width("kg", Font::sans_bold, px), y, "kg", Font::sans_bold, px, dim);
  y += lh;
  for (const sim::HudSlot& sl : hud.slots) {
    if (y > panel_y + panel_h - 3 * lh) break;
    const Rgb8 sc = status_color(sl.status);
    draw_text(img, x, y, detail::fit_text(sl.name, Font::sans, px, c_status - x - 4), Font::sans, px, white);
    fill_rect(img, static_cast<int>(c_status), static_cast<int>(y - px * 0.72), std::max(2, static_cast<int>(px * 0.3)),
              static_cast<int>(px * 0.8), sc);
    draw_text(img, c_status + px * 0.55, y, detail::fit_text(to_string(sl.status), Font::sans, px, c_pid - c_status - px),
              Font::sans, px, sc);
    draw_text(img, c_pid, y, sl.pid ? std::to_string(sl.pid) : "-", Font::mono, px, white);
    const std::string kg = sl.weight_kg > 0 ? fixed(sl.weight_kg, 1) : "-";
    draw_text(img, x + iw - text_width(kg, Font::mono, px), y, kg, Font::mono, px, white);
    y += lh;
  }
  separator();

  // the last messages that fit, newest at the bottom
  draw_text(img, x, y, "Messages", Font::sans_bold, px, dim);
  y += lh;
  const double mlh = px_small * 1.35;
  const double bottom = panel_y + panel_h - m;
  const size_t room = y <= bottom ? static_cast<size_t>((bottom - y) / mlh) + 1 : 0;
  const size_t n = std::min(room, hud.last_messages.size());
  for (size_t i = hud.last_messages.size() - n; i < hud.last_messages.size(); ++i) {
    draw_text(img, x, y, detail::fit_text(hud.last_messages[i], Font::mono, px_small, iw), Font::mono, px_small,
              i + 1 == hud.last_messages.size() ? white : Rgb8{196, 200, 208});
    y += mlh;
  }
}

}  // namespace cargotwin::render
