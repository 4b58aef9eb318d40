#include "mfm/plot/figures.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>

namespace mfm::plot {

namespace {

constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kBlack{0, 0, 0};
constexpr Rgb kInvalidGrey{211, 211, 211};
constexpr Rgb kGridGrey{232, 232, 232};
constexpr Rgb kLegendBorder{160, 160, 160};
constexpr Rgb kTextGrey{90, 90, 90};

constexpr int kTitleScale = 3;
constexpr int kLabelScale = 2;
constexpr int kTickLen_px = 6;
constexpr int kLineThickness_px = 2;
constexpr int kMarkerSize_px = 7;

/// Linear interpolation in a table of colours evenly spaced over [0, 1].
template <std::size_t N>
Rgb interpolate(const std::array<Rgb, N>& table, double t) {
  const double pos = std::clamp(t, 0.0, 1.0) * static_cast<double>(N - 1);
  const std::size_t i = std::min(static_cast<std::size_t>(pos), N - 2);
  const double f = pos - static_cast<double>(i);
  auto mix = [f](std::uint8_t a, std::uint8_t b) {
    return static_cast<std::uint8_t>(std::lround(a + f * (static_cast<double>(b) - a)));
  };
  const Rgb a = table[i], b = table[i + 1];
  return Rgb{mix(a.r, b.r), mix(a.g, b.g), mix(a.b, b.b)};
}

/// A tick label: as many decimals as the step needs, no "-0".
std::string format_tick(double v, double step) {
  if (std::fabs(v) < std::fabs(step) * 1e-9) v = 0.0;
  char buf[64];
  if (!(step > 0) || step < 1e-6 || std::fabs(v) >= 1e7) {
    std::snprintf(buf, sizeof buf, "%.4g", v);
  } else {
    const int decimals = std::max(0, -static_cast<int>(std::floor(std::log10(step) + 1e-9)));
    std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  }
  return buf;
}

/// The step between consecutive ticks of a list from nice_ticks (or 1 if there is only one).
double tick_step(const std::vector<double>& ticks) {
  return ticks.size() >= 2 ? ticks[1] - ticks[0] : (ticks.empty() ? 1.0 : std::fabs(ticks[0]));
}

/// A data range [lo, hi] that is not empty: a zero-width range is widened around its value.
void widen_if_empty(double& lo, double& hi) {
  if (hi - lo > 1e-12 * std::max(1.0, std::max(std::fabs(lo), std::fabs(hi)))) return;
  const double mid = 0.5 * (lo + hi);
  const double pad = mid != 0.0 ? 0.05 * std::fabs(mid) : 1.0;
  lo = mid - pad;
  hi = mid + pad;
}

/// The colour scale of a grid: the 0.5 % to 99.5 % quantiles of its valid values (so that a few
/// extreme cells, e.g. next to a steel column, do not wash out the rest; they saturate), symmetric
/// about zero when diverging. False if no value is valid.
bool colour_range(const Grid& g, bool diverging, double& lo, double& hi) {
  std::vector<double> v;
  for (double x : g.values)
    if (std::isfinite(x)) v.push_back(x);
  if (v.empty()) return false;
  std::sort(v.begin(), v.end());
  const auto at = [&](double q) { return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5)]; };
  lo = at(0.005);
  hi = at(0.995);
  if (diverging) {
    const double m = std::max(std::fabs(lo), std::fabs(hi));
    lo = -m;
    hi = m;
  }
  widen_if_empty(lo, hi);
  return true;
}

/// A rectangle of pixels (left, top, width, height) and the data range it shows: x_min is the left
/// edge of column `left`, x_max the right edge of column left + w - 1; y grows upwards. (Canvas
/// coordinates put pixel centres on integers, hence the half pixel.)
struct Axes {
  int left = 0, top = 0, w = 1, h = 1;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;

  double px(double x) const { return left - 0.5 + (x - x_min) / (x_max - x_min) * w; }
  double py(double y) const { return top - 0.5 + (y_max - y) / (y_max - y_min) * h; }
  /// Data x at the centre of a column, data y at the centre of a row.
  double x_of(int column) const { return x_min + (column - left + 0.5) * (x_max - x_min) / w; }
  double y_of(int row) const { return y_max - (row - top + 0.5) * (y_max - y_min) / h; }

  /// Widens one range about its centre so that a metre has the same length on both axes.
  void make_equal_aspect() {
    const double sx = w / (x_max - x_min), sy = h / (y_max - y_min);
    if (sx > sy) {
      const double half = 0.5 * w / sy, c = 0.5 * (x_min + x_max);
      x_min = c - half;
      x_max = c + half;
    } else {
      const double half = 0.5 * h / sx, c = 0.5 * (y_min + y_max);
      y_min = c - half;
      y_max = c + half;
    }
  }
  std::vector<double> x_ticks() const { return nice_ticks(x_min, x_max, std::max(2, w / 100)); }
  std::vector<double> y_ticks() const { return nice_ticks(y_min, y_max, std::max(2, h / 60)); }
};

int max_label_width(const std::vector<double>& ticks, int scale) {
  int wmax = 0;
  const double step = tick_step(ticks);
  for (double t : ticks) wmax = std::max(wmax, Canvas::text_width(format_tick(t, step), scale));
  return wmax;
}

/// Frame, outward ticks with labels, axis labels. Grid lines first when `grid`.
void draw_axes(Canvas& canvas, const Axes& ax, const std::string& xlabel, const std::string& ylabel,
               bool grid) {
  const auto xt = ax.x_ticks(), yt = ax.y_ticks();
  const double xs = tick_step(xt), ys = tick_step(yt);
  if (grid) {
    canvas.set_clip(ax.left, ax.top, ax.left + ax.w - 1, ax.top + ax.h - 1);
    for (double t : xt) canvas.line(ax.px(t), ax.top, ax.px(t), ax.top + ax.h - 1, kGridGrey);
    for (double t : yt) canvas.line(ax.left, ax.py(t), ax.left + ax.w - 1, ax.py(t), kGridGrey);
    canvas.reset_clip();
  }
  canvas.rect_outline(ax.left - 1, ax.top - 1, ax.w + 2, ax.h + 2, kBlack);
  const int bottom = ax.top + ax.h;  // the frame row below the plot
  TextStyle below{kLabelScale, HAlign::center, VAlign::top, false};
  for (double t : xt) {
    const double x = std::round(ax.px(t));
    canvas.line(x, bottom, x, bottom + kTickLen_px, kBlack);
    canvas.text(static_cast<int>(x), bottom + kTickLen_px + 4, format_tick(t, xs), kBlack, below);
  }
  TextStyle leftof{kLabelScale, HAlign::right, VAlign::middle, false};
  int label_w = 0;
  for (double t : yt) {
    const double y = std::round(ax.py(t));
    canvas.line(ax.left - 1 - kTickLen_px, y, ax.left - 1, y, kBlack);
    const std::string s = format_tick(t, ys);
    label_w = std::max(label_w, Canvas::text_width(s, kLabelScale));
    canvas.text(ax.left - kTickLen_px - 5, static_cast<int>(y), s, kBlack, leftof);
  }
  if (!xlabel.empty()) {
    const int y = bottom + kTickLen_px + 4 + Canvas::text_height("0", kLabelScale) + 8;
    canvas.text(ax.left + ax.w / 2, y, xlabel, kBlack, below);
  }
  if (!ylabel.empty()) {
    TextStyle vert{kLabelScale, HAlign::right, VAlign::middle, true};
    canvas.text(ax.left - kTickLen_px - 5 - label_w - 10, ax.top + ax.h / 2, ylabel, kBlack, vert);
  }
}

/// Room needed left of a plot box for y tick labels and a vertical axis label.
int left_margin(int ytick_label_w, bool has_ylabel) {
  return 12 + (has_ylabel ? Canvas::text_height("y", kLabelScale) + 10 : 0) + ytick_label_w +
         kTickLen_px + 6;
}

/// Room needed below a plot box for x tick labels and an axis label.
int bottom_margin(bool has_xlabel) {
  const int th = Canvas::text_height("0", kLabelScale);
  return kTickLen_px + 4 + th + (has_xlabel ? 8 + th : 0) + 12;
}

// ---------------------------------------------------------------------------------------------
// Heatmaps

struct GridExtent {
  double x_min, x_max, y_min, y_max;
};

GridExtent extent_of(const Grid& g) {
  return {g.x0_m - 0.5 * g.cell_m, g.x0_m + (g.nx - 0.5) * g.cell_m, g.y0_m - 0.5 * g.cell_m,
          g.y0_m + (g.ny - 0.5) * g.cell_m};
}

void check_grid(const HeatmapPanel& p, std::size_t index) {
  const Grid& g = p.grid;
  const std::string who = "save_heatmaps: panel " + std::to_string(index) +
                          (p.title.empty() ? "" : " ('" + p.title + "')") + ": ";
  if (g.nx <= 0 || g.ny <= 0)
    throw std::invalid_argument(who + "grid size must be positive, got nx = " +
                                std::to_string(g.nx) + ", ny = " + std::to_string(g.ny));
  if (static_cast<long long>(g.nx) * g.ny != static_cast<long long>(g.values.size()))
    throw std::invalid_argument(who + "grid is " + std::to_string(g.nx) + " x " +
                                std::to_string(g.ny) + " cells but has " +
                                std::to_string(g.values.size()) + " values");
  if (!(g.cell_m > 0) || !std::isfinite(g.cell_m))
    throw std::invalid_argument(who + "cell_m must be positive and finite");
  if (!std::isfinite(g.x0_m) || !std::isfinite(g.y0_m))
    throw std::invalid_argument(who + "grid origin x0_m, y0_m must be finite");
}

/// Draws one panel whose plot box is already placed in `ax` (its data range is set here).
void draw_heatmap_panel(Canvas& canvas, Axes ax, const HeatmapPanel& p, bool diverging) {
  const Grid& g = p.grid;
  const GridExtent e = extent_of(g);
  ax.x_min = e.x_min;
  ax.x_max = e.x_max;
  ax.y_min = e.y_min;
  ax.y_max = e.y_max;
  ax.make_equal_aspect();

  double lo = 0, hi = 0;
  const bool any_valid = colour_range(g, diverging, lo, hi);

  // Cells, by sampling each pixel of the plot box (nearest cell; no gaps whatever the scale).
  const double gx0 = e.x_min, gy0 = e.y_min;
  for (int row = ax.top; row < ax.top + ax.h; ++row) {
    const double iy_f = std::floor((ax.y_of(row) - gy0) / g.cell_m);
    if (iy_f < 0 || iy_f >= g.ny) continue;
    const auto iy = static_cast<std::size_t>(iy_f);
    for (int col = ax.left; col < ax.left + ax.w; ++col) {
      const double ix_f = std::floor((ax.x_of(col) - gx0) / g.cell_m);
      if (ix_f < 0 || ix_f >= g.nx) continue;
      const double v = g.values[iy * static_cast<std::size_t>(g.nx) + static_cast<std::size_t>(ix_f)];
      canvas.set_pixel(col, row,
                       std::isfinite(v) ? colormap((v - lo) / (hi - lo), diverging) : kInvalidGrey);
    }
  }
  draw_axes(canvas, ax, "x east [m]", "y north [m]", false);
  if (!p.title.empty())
    canvas.text(ax.left + ax.w / 2, ax.top - 12, p.title, kBlack,
                TextStyle{kLabelScale, HAlign::center, VAlign::bottom, false});
  if (!any_valid) {
    canvas.text(ax.left + ax.w / 2, ax.top + ax.h / 2, "no valid cells", kTextGrey,
                TextStyle{kLabelScale, HAlign::center, VAlign::middle, false});
    return;
  }

  // Colour bar right of the plot box, as tall as it, with ticks and the unit above.
  const int bar_x = ax.left + ax.w + 16, bar_w = 18;
  Axes bar;
  bar.left = bar_x;
  bar.top = ax.top;
  bar.w = bar_w;
  bar.h = ax.h;
  bar.y_min = lo;
  bar.y_max = hi;
  for (int row = bar.top; row < bar.top + bar.h; ++row)
    canvas.fill_rect(bar_x, row, bar_w, 1, colormap((bar.y_of(row) - lo) / (hi - lo), diverging));
  canvas.rect_outline(bar_x - 1, bar.top - 1, bar_w + 2, bar.h + 2, kBlack);
  const auto ticks = nice_ticks(lo, hi, std::max(2, bar.h / 45));
  const double step = tick_step(ticks);
  for (double t : ticks) {
    const double y = std::round(bar.py(t));
    canvas.line(bar_x + bar_w, y, bar_x + bar_w + 5, y, kBlack);
    canvas.text(bar_x + bar_w + 12, static_cast<int>(y), format_tick(t, step), kBlack,
                TextStyle{kLabelScale, HAlign::left, VAlign::middle, false});
  }
  if (!p.unit.empty())
    canvas.text(bar_x + bar_w / 2, ax.top - 12, "[" + p.unit + "]", kBlack,
                TextStyle{kLabelScale, HAlign::center, VAlign::bottom, false});
}

/// Widest colour-bar tick label of a panel (0 for an all-invalid one).
int bar_label_width(const HeatmapPanel& p, bool diverging, int bar_h) {
  double lo = 0, hi = 0;
  if (!colour_range(p.grid, diverging, lo, hi)) return 0;
  int w = max_label_width(nice_ticks(lo, hi, std::max(2, bar_h / 45)), kLabelScale);
  if (!p.unit.empty()) w = std::max(w, Canvas::text_width("[" + p.unit + "]", kLabelScale) / 2 - 12);
  return w;
}

// ---------------------------------------------------------------------------------------------
// XY plots

/// Points (in pixels) along every series, a few pixels apart, for choosing the legend corner.
std::vector<std::pair<double, double>> sample_pixels(const std::vector<Series>& series,
                                                     const Axes& ax) {
  std::vector<std::pair<double, double>> out;
  for (const Series& s : series) {
    bool have_prev = false;
    double qx = 0, qy = 0;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) {
        have_prev = false;
        continue;
      }
      const double x = ax.px(s.x[i]), y = ax.py(s.y[i]);
      if (have_prev && s.line) {
        const double len = std::hypot(x - qx, y - qy);
        const int n = static_cast<int>(std::min(2000.0, std::ceil(len / 4.0)));
        for (int k = 1; k < n; ++k) {
          const double f = static_cast<double>(k) / n;
          out.emplace_back(qx + f * (x - qx), qy + f * (y - qy));
        }
      }
      out.emplace_back(x, y);
      qx = x;
      qy = y;
      have_prev = true;
    }
  }
  return out;
}

void draw_legend(Canvas& canvas, const std::vector<Series>& series, const Axes& ax) {
  std::vector<const Series*> entries;
  int label_w = 0;
  for (const Series& s : series)
    if (!s.label.empty()) {
      entries.push_back(&s);
      label_w = std::max(label_w, Canvas::text_width(s.label, kLabelScale));
    }
  if (entries.empty()) return;
  const int row_h = 24, sample_w = 32, pad = 10;
  const int box_w = pad + sample_w + 8 + label_w + pad;
  const int box_h = pad + static_cast<int>(entries.size()) * row_h + pad - 6;
  const int inset = 10;
  // The corner whose box covers the fewest plotted pixels.
  const std::array<std::pair<int, int>, 4> corners = {{
      {ax.left + ax.w - inset - box_w, ax.top + inset},           // upper right
      {ax.left + inset, ax.top + inset},                          // upper left
      {ax.left + ax.w - inset - box_w, ax.top + ax.h - inset - box_h},  // lower right
      {ax.left + inset, ax.top + ax.h - inset - box_h},           // lower left
  }};
  const auto pts = sample_pixels(series, ax);
  std::size_t best = 0, best_count = std::numeric_limits<std::size_t>::max();
  for (std::size_t c = 0; c < corners.size(); ++c) {
    std::size_t count = 0;
    for (const auto& p : pts)
      if (p.first >= corners[c].first && p.first < corners[c].first + box_w &&
          p.second >= corners[c].second && p.second < corners[c].second + box_h)
        ++count;
    if (count < best_count) {
      best_count = count;
      best = c;
    }
  }
  const int bx = corners[best].first, by = corners[best].second;
  canvas.fill_rect(bx, by, box_w, box_h, kWhite);
  canvas.rect_outline(bx, by, box_w, box_h, kLegendBorder);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const Series& s = *entries[i];
    const int cy = by + pad + static_cast<int>(i) * row_h + 7;
    const int x0 = bx + pad;
    if (s.line) canvas.line(x0, cy, x0 + sample_w - 1, cy, s.color, kLineThickness_px + 1);
    if (s.markers || !s.line)
      canvas.marker(x0 + sample_w / 2.0, cy, Marker::circle, kMarkerSize_px + 1, s.color);
    canvas.text(x0 + sample_w + 8, cy, s.label, kBlack,
                TextStyle{kLabelScale, HAlign::left, VAlign::middle, false});
  }
}

}  // namespace

// ---------------------------------------------------------------------------------------------

Rgb palette(std::size_t i) {
  static constexpr std::array<Rgb, 10> kTableau10 = {{{31, 119, 180},
                                                      {255, 127, 14},
                                                      {44, 160, 44},
                                                      {214, 39, 40},
                                                      {148, 103, 189},
                                                      {140, 86, 75},
                                                      {227, 119, 194},
                                                      {127, 127, 127},
                                                      {188, 189, 34},
                                                      {23, 190, 207}}};
  return kTableau10[i % kTableau10.size()];
}

Rgb colormap(double t, bool diverging) {
  if (std::isnan(t)) return kInvalidGrey;
  // matplotlib's viridis sampled at 0, 0.1, ..., 1.
  static constexpr std::array<Rgb, 11> kViridis = {{{68, 1, 84},
                                                    {72, 36, 117},
                                                    {65, 68, 135},
                                                    {53, 95, 141},
                                                    {42, 120, 142},
                                                    {33, 145, 140},
                                                    {34, 168, 132},
                                                    {68, 191, 112},
                                                    {122, 209, 81},
                                                    {189, 223, 38},
                                                    {253, 231, 37}}};
  // Blue-white-red after ColorBrewer RdBu, with a pure white centre.
  static constexpr std::array<Rgb, 7> kBlueWhiteRed = {{{33, 102, 172},
                                                        {103, 169, 207},
                                                        {209, 229, 240},
                                                        {255, 255, 255},
                                                        {253, 219, 199},
                                                        {239, 138, 98},
                                                        {178, 24, 43}}};
  return diverging ? interpolate(kBlueWhiteRed, t) : interpolate(kViridis, t);
}

std::vector<double> nice_ticks(double lo, double hi, int max_ticks) {
  if (!std::isfinite(lo) || !std::isfinite(hi)) return {};
  if (lo > hi) std::swap(lo, hi);
  if (lo == hi) return {lo};
  const int n = std::max(2, max_ticks);
  const double raw = (hi - lo) / n;
  // step = kSteps[k] * 10^e; values are formed as (i * kSteps[k]) scaled by an exact power of ten,
  // so that 3 * 0.2 comes out as 0.6, not 0.6000000000000001.
  static constexpr double kSteps[3] = {1.0, 2.0, 5.0};
  int e = static_cast<int>(std::floor(std::log10(raw)));
  const double f = raw / std::pow(10.0, e);
  int k = f <= 1.0 ? 0 : f <= 2.0 ? 1 : f <= 5.0 ? 2 : 3;
  if (k == 3) {
    k = 0;
    ++e;
  }
  std::vector<double> ticks;
  for (int attempt = 0; attempt < 4; ++attempt) {
    const double p10 = std::pow(10.0, std::abs(e));
    auto value = [&](double i) { return e < 0 ? i * kSteps[k] / p10 : i * kSteps[k] * p10; };
    const double step = value(1.0);
    ticks.clear();
    const double eps = step * 1e-9;
    const double first = std::ceil((lo - eps) / step);
    const double last = std::floor((hi + eps) / step);
    for (double i = first; i <= last && ticks.size() <= static_cast<std::size_t>(n) + 1; i += 1.0) {
      const double v = value(i);
      ticks.push_back(std::fabs(v) < eps ? 0.0 : v);
    }
    if (ticks.size() >= 2) break;
    if (--k < 0) {  // the next smaller step of the 1-2-5 sequence
      k = 2;
      --e;
    }
  }
  return ticks;
}

void save_heatmaps(const std::vector<HeatmapPanel>& panels, const std::string& title, bool diverging,
                   const std::filesystem::path& png) {
  if (panels.empty()) throw std::invalid_argument("save_heatmaps: no panels to draw");
  for (std::size_t i = 0; i < panels.size(); ++i) check_grid(panels[i], i);

  const int n = static_cast<int>(panels.size());
  const int cols = n <= 3 ? n : (n == 4 ? 2 : static_cast<int>(std::ceil(std::sqrt(n))));
  const int rows = (n + cols - 1) / cols;

  // One plot box size for all panels, from the largest extents (equal aspect inside each box).
  double ex = 0, ey = 0;
  for (const auto& p : panels) {
    const GridExtent e = extent_of(p.grid);
    ex = std::max(ex, e.x_max - e.x_min);
    ey = std::max(ey, e.y_max - e.y_min);
  }
  const double aspect = std::clamp(ey / ex, 0.3, 3.0);
  const int base = n == 1 ? 560 : 440;
  Axes box;
  box.w = aspect <= 1.0 ? base : static_cast<int>(std::lround(base / aspect));
  box.h = aspect <= 1.0 ? static_cast<int>(std::lround(base * aspect)) : base;

  // Margins from the widest tick labels over all panels.
  int ytick_w = 0, bar_w = 0;
  for (const auto& p : panels) {
    Axes a = box;
    const GridExtent e = extent_of(p.grid);
    a.x_min = e.x_min;
    a.x_max = e.x_max;
    a.y_min = e.y_min;
    a.y_max = e.y_max;
    a.make_equal_aspect();
    ytick_w = std::max(ytick_w, max_label_width(a.y_ticks(), kLabelScale));
    bar_w = std::max(bar_w, bar_label_width(p, diverging, box.h));
  }
  const int margin_l = left_margin(ytick_w, true);
  const int margin_t = Canvas::text_height("T", kLabelScale) + 24;
  const int margin_b = bottom_margin(true);
  const int margin_r = 16 + 18 + 12 + bar_w + 24;
  const int slot_w = margin_l + box.w + margin_r;
  const int slot_h = margin_t + box.h + margin_b;
  const int title_h = title.empty() ? 8 : Canvas::text_height(title, kTitleScale) + 24;

  Canvas canvas(cols * slot_w + 16, title_h + rows * slot_h + 8, kWhite);
  if (!title.empty())
    canvas.text(canvas.width() / 2, 14, title, kBlack,
                TextStyle{kTitleScale, HAlign::center, VAlign::top, false});
  for (int i = 0; i < n; ++i) {
    Axes a = box;
    a.left = 8 + (i % cols) * slot_w + margin_l;
    a.top = title_h + (i / cols) * slot_h + margin_t;
    draw_heatmap_panel(canvas, a, panels[static_cast<std::size_t>(i)], diverging);
  }
  canvas.save_png(png);
}

void save_xy_plot(const std::vector<Series>& series, const XyPlotOptions& options,
                  const std::filesystem::path& png) {
  if (options.width < 300 || options.height < 200 || options.width > 10000 ||
      options.height > 10000)
    throw std::invalid_argument("save_xy_plot: image size must be 300..10000 x 200..10000 pixels, got " +
                                std::to_string(options.width) + " x " +
                                std::to_string(options.height));
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo, y_lo = x_lo, y_hi = -x_lo;
  for (std::size_t i = 0; i < series.size(); ++i) {
    const Series& s = series[i];
    if (s.x.size() != s.y.size())
      throw std::invalid_argument("save_xy_plot: series " + std::to_string(i) +
                                  (s.label.empty() ? "" : " ('" + s.label + "')") + " has " +
                                  std::to_string(s.x.size()) + " x values but " +
                                  std::to_string(s.y.size()) + " y values");
    for (std::size_t k = 0; k < s.x.size(); ++k) {
      if (!std::isfinite(s.x[k]) || !std::isfinite(s.y[k])) continue;
      x_lo = std::min(x_lo, s.x[k]);
      x_hi = std::max(x_hi, s.x[k]);
      y_lo = std::min(y_lo, s.y[k]);
      y_hi = std::max(y_hi, s.y[k]);
    }
  }
  const bool any_data = x_lo <= x_hi;
  if (!any_data) {
    x_lo = y_lo = 0.0;
    x_hi = y_hi = 1.0;
  }
  widen_if_empty(x_lo, x_hi);
  widen_if_empty(y_lo, y_hi);
  const double mx = 0.04 * (x_hi - x_lo), my = 0.04 * (y_hi - y_lo);

  const int title_h =
      options.title.empty() ? 16 : Canvas::text_height(options.title, kTitleScale) + 32;
  Axes ax;
  ax.x_min = x_lo - mx;
  ax.x_max = x_hi + mx;
  ax.y_min = y_lo - my;
  ax.y_max = y_hi + my;
  const int margin_b = bottom_margin(!options.xlabel.empty());
  ax.top = title_h;
  ax.h = std::max(50, options.height - title_h - margin_b);
  // The left margin depends on the y tick labels, which depend (with equal aspect) on the box width.
  int margin_l = left_margin(Canvas::text_width("-0000.0", kLabelScale), !options.ylabel.empty());
  for (int pass = 0; pass < 3; ++pass) {
    Axes a = ax;
    a.left = margin_l;
    a.w = std::max(50, options.width - margin_l - 36);
    if (options.equal_aspect) a.make_equal_aspect();
    const int m = left_margin(max_label_width(a.y_ticks(), kLabelScale), !options.ylabel.empty());
    if (m == margin_l || pass == 2) {
      ax = a;
      break;
    }
    margin_l = m;
  }

  Canvas canvas(options.width, options.height, kWhite);
  draw_axes(canvas, ax, options.xlabel, options.ylabel, true);
  canvas.set_clip(ax.left, ax.top, ax.left + ax.w - 1, ax.top + ax.h - 1);
  for (const Series& s : series) {
    std::vector<double> xs(s.x.size()), ys(s.y.size());
    for (std::size_t k = 0; k < s.x.size(); ++k) {
      const bool ok = std::isfinite(s.x[k]) && std::isfinite(s.y[k]);
      xs[k] = ok ? ax.px(s.x[k]) : std::numeric_limits<double>::quiet_NaN();
      ys[k] = ok ? ax.py(s.y[k]) : std::numeric_limits<double>::quiet_NaN();
    }
    if (s.line) canvas.polyline(xs, ys, s.color, kLineThickness_px);
    if (s.markers || !s.line)
      for (std::size_t k = 0; k < xs.size(); ++k)
        canvas.marker(xs[k], ys[k], Marker::circle, kMarkerSize_px, s.color);
  }
  canvas.reset_clip();
  if (!any_data)
    canvas.text(ax.left + ax.w / 2, ax.top + ax.h / 2, "no data", kTextGrey,
                TextStyle{kLabelScale, HAlign::center, VAlign::middle, false});
  draw_legend(canvas, series, ax);
  if (!options.title.empty())
    canvas.text(ax.left + ax.w / 2, 14, options.title, kBlack,
                TextStyle{kTitleScale, HAlign::center, VAlign::top, false});
  canvas.save_png(png);
}

}  // namespace mfm::plot
