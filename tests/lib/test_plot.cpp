// The PNG plotting module: canvas primitives, PNG round trip, heatmaps and xy plots, read back
// with stb_image and checked pixel by pixel.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "mfm/plot/canvas.hpp"
#include "mfm/plot/figures.hpp"
#include "test_data.hpp"

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wsign-conversion"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#pragma GCC diagnostic ignored "-Wdouble-promotion"
#define STB_IMAGE_STATIC
#define STB_IMAGE_IMPLEMENTATION
#define STBI_ONLY_PNG
#include <stb/stb_image.h>
#pragma GCC diagnostic pop

namespace {

namespace fs = std::filesystem;
using mfm::plot::Canvas;
using mfm::plot::Rgb;

constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kRed{255, 0, 0};
constexpr Rgb kInvalidGrey{211, 211, 211};  // documented colour of invalid heatmap cells
const double kNaN = std::numeric_limits<double>::quiet_NaN();

/// A PNG read back from disk (RGB).
struct Image {
  int w = 0, h = 0;
  std::vector<unsigned char> px;
  Rgb at(int x, int y) const {
    const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
                           static_cast<std::size_t>(x)) * 3;
    return Rgb{px[i], px[i + 1], px[i + 2]};
  }
};

Image load_png(const fs::path& path) {
  int w = 0, h = 0, n = 0;
  unsigned char* data = stbi_load(path.string().c_str(), &w, &h, &n, 3);
  EXPECT_NE(data, nullptr) << path << ": " << stbi_failure_reason();
  Image img;
  if (!data) return img;
  img.w = w;
  img.h = h;
  img.px.assign(data, data + static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 3);
  stbi_image_free(data);
  return img;
}

/// Strongly coloured (not white, grey or black): what the viridis cells and colour bar are.
bool saturated(Rgb c) {
  const int mx = std::max({c.r, c.g, c.b}), mn = std::min({c.r, c.g, c.b});
  return mx - mn > 30;
}

/// The longest run of saturated pixels in any row: (row, first column, last column).
struct PixelRun {
  int y = -1, x0 = 0, x1 = -1;
  int length() const { return x1 - x0 + 1; }
};
PixelRun longest_saturated_run(const Image& img) {
  PixelRun best;
  for (int y = 0; y < img.h; ++y) {
    int start = -1;
    for (int x = 0; x <= img.w; ++x) {
      const bool s = x < img.w && saturated(img.at(x, y));
      if (s && start < 0) start = x;
      if (!s && start >= 0) {
        if (x - start > best.length()) best = PixelRun{y, start, x - 1};
        start = -1;
      }
    }
  }
  return best;
}

mfm::plot::Grid gradient_grid(int nx, int ny) {
  mfm::plot::Grid g;
  g.x0_m = -3.0;
  g.y0_m = 5.0;
  g.cell_m = 0.5;
  g.nx = nx;
  g.ny = ny;
  for (int iy = 0; iy < ny; ++iy)
    for (int ix = 0; ix < nx; ++ix) g.values.push_back(20.0 + 1.5 * ix);  // grows east only
  return g;
}

// ---------------------------------------------------------------------------------------------

TEST(PlotCanvas, LineIsDrawnWhereAskedAndNowhereElse) {
  Canvas c(100, 100, kWhite);
  c.line(10, 10, 90, 10, kRed);
  for (int x = 10; x <= 90; ++x) EXPECT_EQ(c.pixel(x, 10), kRed) << "x = " << x;
  EXPECT_EQ(c.pixel(9, 10), kWhite);
  EXPECT_EQ(c.pixel(91, 10), kWhite);
  EXPECT_EQ(c.pixel(50, 9), kWhite);
  EXPECT_EQ(c.pixel(50, 11), kWhite);
  EXPECT_EQ(c.pixel(50, 50), kWhite);
}

TEST(PlotCanvas, DiagonalLineIsConnectedAndThicknessWidens) {
  Canvas c(100, 100, kWhite);
  c.line(0, 0, 99, 99, kRed);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(c.pixel(i, i), kRed);
  EXPECT_EQ(c.pixel(10, 12), kWhite);

  Canvas t(100, 100, kWhite);
  t.line(10, 50, 90, 50, kRed, 3);
  for (int x = 10; x <= 90; ++x)
    for (int y = 49; y <= 51; ++y) EXPECT_EQ(t.pixel(x, y), kRed) << x << "," << y;
  EXPECT_EQ(t.pixel(50, 48), kWhite);
  EXPECT_EQ(t.pixel(50, 52), kWhite);
}

TEST(PlotCanvas, LinesFarOutsideAreClippedAndNanIsSkipped) {
  Canvas c(50, 50, kWhite);
  c.line(-1e12, 25, 1e12, 25, kRed);  // must not loop for ever; draws the visible row
  for (int x = 0; x < 50; ++x) EXPECT_EQ(c.pixel(x, 25), kRed);
  c.line(kNaN, 0, 10, 10, kRed);
  EXPECT_EQ(c.pixel(10, 10), kWhite);

  c.set_clip(0, 0, 24, 49);
  c.line(0, 5, 49, 5, kRed);
  EXPECT_EQ(c.pixel(24, 5), kRed);
  EXPECT_EQ(c.pixel(25, 5), kWhite);
}

TEST(PlotCanvas, PolylineBreaksAtNan) {
  Canvas c(100, 100, kWhite);
  c.polyline({10, 40, kNaN, 60, 90}, {20, 20, 20, 20, 20}, kRed);
  EXPECT_EQ(c.pixel(10, 20), kRed);
  EXPECT_EQ(c.pixel(40, 20), kRed);
  EXPECT_EQ(c.pixel(50, 20), kWhite);  // the gap between the pieces
  EXPECT_EQ(c.pixel(60, 20), kRed);
  EXPECT_EQ(c.pixel(90, 20), kRed);
  EXPECT_THROW(c.polyline({1, 2}, {1}, kRed), std::invalid_argument);
}

TEST(PlotCanvas, MarkersAndRectangles) {
  Canvas c(60, 60, kWhite);
  c.marker(20, 20, mfm::plot::Marker::circle, 7, kRed);
  EXPECT_EQ(c.pixel(20, 20), kRed);
  EXPECT_EQ(c.pixel(23, 20), kRed);
  EXPECT_EQ(c.pixel(23, 23), kWhite);  // a disc, not a square
  EXPECT_EQ(c.pixel(25, 20), kWhite);
  c.marker(40, 40, mfm::plot::Marker::square, 5, kRed);
  EXPECT_EQ(c.pixel(42, 42), kRed);
  EXPECT_EQ(c.pixel(43, 40), kWhite);
  c.fill_rect(0, 50, 10, 5, kRed);
  EXPECT_EQ(c.pixel(9, 54), kRed);
  EXPECT_EQ(c.pixel(10, 54), kWhite);
  EXPECT_EQ(c.pixel(9, 55), kWhite);
}

TEST(PlotCanvas, TextChangesPixelsInsideItsBoxOnly) {
  for (const bool vertical : {false, true}) {
    Canvas c(200, 200, kWhite);
    const std::string s = "Mag 12.5 uT";
    const int scale = 2;
    mfm::plot::TextStyle style;
    style.scale = scale;
    style.vertical = vertical;
    c.text(20, 30, s, kRed, style);
    const int tw = Canvas::text_width(s, scale), th = Canvas::text_height(s, scale);
    ASSERT_GT(tw, 50);
    ASSERT_GE(th, 14);
    const int bw = vertical ? th : tw, bh = vertical ? tw : th;
    int inside = 0, outside = 0;
    for (int y = 0; y < 200; ++y)
      for (int x = 0; x < 200; ++x) {
        if (c.pixel(x, y) == kWhite) continue;
        EXPECT_EQ(c.pixel(x, y), kRed);
        const bool in = x >= 20 && x < 20 + bw && y >= 30 && y < 30 + bh;
        (in ? inside : outside)++;
      }
    EXPECT_GT(inside, 100) << "vertical = " << vertical;
    EXPECT_EQ(outside, 0) << "vertical = " << vertical;
  }
  EXPECT_EQ(Canvas::text_width("ab", 4), 2 * Canvas::text_width("ab", 2));
}

TEST(PlotCanvas, SavePngRoundTripsAndLeavesNothingOnFailure) {
  const fs::path dir = mfm::test::scratch_dir("plot_canvas");
  Canvas c(123, 45, Rgb{10, 20, 30});
  c.line(10, 10, 90, 10, kRed);
  c.save_png(dir / "c.png");
  const Image img = load_png(dir / "c.png");
  ASSERT_EQ(img.w, 123);
  ASSERT_EQ(img.h, 45);
  EXPECT_EQ(img.at(50, 10), kRed);
  EXPECT_EQ(img.at(50, 30), (Rgb{10, 20, 30}));

  EXPECT_THROW(c.save_png(dir / "missing" / "c.png"), std::runtime_error);
  EXPECT_FALSE(fs::exists(dir / "missing"));
  std::size_t files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file() ? 1 : 0;
  EXPECT_EQ(files, 1u);  // no temporary left behind
  EXPECT_THROW(Canvas(0, 10), std::invalid_argument);
  EXPECT_THROW(c.pixel(123, 0), std::out_of_range);
}

// ---------------------------------------------------------------------------------------------

TEST(PlotFigures, NiceTicksAreRoundAndInside) {
  const auto t = mfm::plot::nice_ticks(-3.2, 17.9, 6);
  ASSERT_GE(t.size(), 3u);
  ASSERT_LE(t.size(), 7u);
  const double step = t[1] - t[0];
  EXPECT_NEAR(step, 5.0, 1e-12);
  for (std::size_t i = 0; i < t.size(); ++i) {
    EXPECT_GE(t[i], -3.2);
    EXPECT_LE(t[i], 17.9);
    EXPECT_NEAR(std::remainder(t[i], step), 0.0, 1e-9);
  }
  EXPECT_EQ(mfm::plot::nice_ticks(0.0, 1.0, 5), (std::vector<double>{0, 0.2, 0.4, 0.6, 0.8, 1.0}));
  EXPECT_GE(mfm::plot::nice_ticks(0.11, 0.19, 2).size(), 2u);
  EXPECT_EQ(mfm::plot::nice_ticks(2.0, 2.0, 5), (std::vector<double>{2.0}));
  EXPECT_TRUE(mfm::plot::nice_ticks(0.0, kNaN, 5).empty());
}

TEST(PlotFigures, ColormapsAndPalette) {
  // viridis: green grows monotonically from dark purple to yellow.
  int prev_g = -1;
  for (int i = 0; i <= 100; ++i) {
    const Rgb c = mfm::plot::colormap(i / 100.0, false);
    EXPECT_GE(c.g, prev_g);
    prev_g = c.g;
  }
  EXPECT_EQ(mfm::plot::colormap(0.5, true), kWhite);
  const Rgb lo = mfm::plot::colormap(0.0, true), hi = mfm::plot::colormap(1.0, true);
  EXPECT_GT(lo.b, lo.r);  // blue end
  EXPECT_GT(hi.r, hi.b);  // red end
  for (std::size_t i = 0; i < 10; ++i)
    for (std::size_t j = i + 1; j < 10; ++j) EXPECT_NE(mfm::plot::palette(i), mfm::plot::palette(j));
}

TEST(PlotFigures, HeatmapColourGrowsAlongEastAndNanCellIsGrey) {
  const fs::path dir = mfm::test::scratch_dir("plot_heatmap");
  const int nx = 10, ny = 10;
  mfm::plot::Grid g = gradient_grid(nx, ny);
  const int nan_ix = 2, nan_iy = 7;  // west, north of centre
  g.values[static_cast<std::size_t>(nan_iy * nx + nan_ix)] = kNaN;
  mfm::plot::save_heatmaps({{"north", "uT", g}}, "gradient", false, dir / "h.png");
  const Image img = load_png(dir / "h.png");
  ASSERT_GT(img.w, 300);
  ASSERT_GT(img.h, 300);

  // The plot's widest coloured row: colour must rise monotonically west to east across all cells.
  const PixelRun run = longest_saturated_run(img);
  ASSERT_GT(run.length(), 200);
  int prev_g = -1, distinct = 0;
  for (int x = run.x0; x <= run.x1; ++x) {
    const Rgb c = img.at(x, run.y);
    EXPECT_GE(c.g, prev_g) << "x = " << x;
    if (c.g != prev_g) ++distinct;
    prev_g = c.g;
  }
  EXPECT_EQ(distinct, nx);  // one colour per cell
  EXPECT_LE(std::abs(img.at(run.x0, run.y).g - mfm::plot::colormap(0.0, false).g), 1);
  EXPECT_LE(std::abs(img.at(run.x1, run.y).g - mfm::plot::colormap(1.0, false).g), 1);

  // The plot box: columns from the run, rows from the contiguous coloured column at its west edge.
  const int col = run.x0 + 1;
  int top = run.y, bottom = run.y;
  while (top > 0 && saturated(img.at(col, top - 1))) --top;
  while (bottom + 1 < img.h && saturated(img.at(col, bottom + 1))) ++bottom;
  ASSERT_GT(bottom - top, 200);
  // The grey pixels are the NaN cell: one block, at its place with north up.
  int n_grey = 0;
  double sx = 0, sy = 0;
  int gx0 = img.w, gx1 = -1, gy0 = img.h, gy1 = -1;
  for (int y = top; y <= bottom; ++y)
    for (int x = run.x0; x <= run.x1; ++x)
      if (img.at(x, y) == kInvalidGrey) {
        ++n_grey;
        sx += x;
        sy += y;
        gx0 = std::min(gx0, x);
        gx1 = std::max(gx1, x);
        gy0 = std::min(gy0, y);
        gy1 = std::max(gy1, y);
      }
  ASSERT_GT(n_grey, 100);
  EXPECT_EQ(n_grey, (gx1 - gx0 + 1) * (gy1 - gy0 + 1));  // a filled rectangle
  const double fx = (sx / n_grey - run.x0) / (run.x1 - run.x0 + 1);
  const double fy = (sy / n_grey - top) / (bottom - top + 1);
  EXPECT_NEAR(fx, (nan_ix + 0.5) / nx, 0.03);
  EXPECT_NEAR(fy, 1.0 - (nan_iy + 0.5) / ny, 0.03);  // row 0 of the image is north
}

TEST(PlotFigures, HeatmapWithoutNanHasNoGreyAndFourPanelsMakeTwoByTwo) {
  const fs::path dir = mfm::test::scratch_dir("plot_heatmap4");
  const mfm::plot::Grid g = gradient_grid(8, 6);
  mfm::plot::save_heatmaps({{"north", "uT", g}}, "", false, dir / "one.png");
  const Image one = load_png(dir / "one.png");
  std::size_t grey = 0;
  for (int y = 0; y < one.h; ++y)
    for (int x = 0; x < one.w; ++x) grey += one.at(x, y) == kInvalidGrey ? 1 : 0;
  EXPECT_EQ(grey, 0u);

  mfm::plot::save_heatmaps({{"north", "uT", g}, {"east", "uT", g}, {"vertical", "uT", g},
                            {"magnitude", "uT", g}},
                           "Fig. 9", false, dir / "four.png");
  const Image four = load_png(dir / "four.png");
  mfm::plot::save_heatmaps({{"north", "uT", g}, {"east", "uT", g}}, "Fig. 9", false,
                           dir / "two.png");
  const Image two = load_png(dir / "two.png");
  EXPECT_EQ(four.w, two.w);           // two columns
  EXPECT_GT(four.h, two.h * 3 / 2);  // two rows
}

TEST(PlotFigures, HeatmapEdgeCasesDrawAndBadGridsThrow) {
  const fs::path dir = mfm::test::scratch_dir("plot_heatmap_edge");
  mfm::plot::Grid constant = gradient_grid(5, 4);
  std::fill(constant.values.begin(), constant.values.end(), 42.0);
  mfm::plot::Grid empty = constant;
  std::fill(empty.values.begin(), empty.values.end(), kNaN);
  EXPECT_NO_THROW(mfm::plot::save_heatmaps({{"c", "uT", constant}, {"e", "uT", empty}}, "edge",
                                           true, dir / "edge.png"));
  const Image img = load_png(dir / "edge.png");
  std::size_t grey = 0;
  for (int y = 0; y < img.h; ++y)
    for (int x = 0; x < img.w; ++x) grey += img.at(x, y) == kInvalidGrey ? 1 : 0;
  EXPECT_GT(grey, 10000u);  // the all-NaN panel is drawn, grey

  EXPECT_THROW(mfm::plot::save_heatmaps({}, "t", false, dir / "x.png"), std::invalid_argument);
  mfm::plot::Grid bad = gradient_grid(5, 4);
  bad.values.pop_back();
  EXPECT_THROW(mfm::plot::save_heatmaps({{"b", "uT", bad}}, "t", false, dir / "x.png"),
               std::invalid_argument);
  bad = gradient_grid(5, 4);
  bad.cell_m = 0.0;
  EXPECT_THROW(mfm::plot::save_heatmaps({{"b", "uT", bad}}, "t", false, dir / "x.png"),
               std::invalid_argument);
  bad = mfm::plot::Grid{};
  EXPECT_THROW(mfm::plot::save_heatmaps({{"b", "uT", bad}}, "t", false, dir / "x.png"),
               std::invalid_argument);
  EXPECT_FALSE(fs::exists(dir / "x.png"));
}

TEST(PlotFigures, XyPlotDrawsSeriesAtItsSizeAndBreaksAtNan) {
  const fs::path dir = mfm::test::scratch_dir("plot_xy");
  const Rgb c0 = mfm::plot::palette(0), c1 = mfm::plot::palette(3);
  mfm::plot::Series a{"truth", {0, 10, 10, 0, 0}, {0, 0, 5, 5, 0}, c0, true, false};
  mfm::plot::Series b{"landmarks", {2, 8}, {1, 4}, c1, false, true};
  mfm::plot::XyPlotOptions opt;
  opt.title = "trajectory";
  opt.xlabel = "x east [m]";
  opt.ylabel = "y north [m]";
  opt.equal_aspect = true;
  opt.width = 640;
  opt.height = 480;
  mfm::plot::save_xy_plot({a, b}, opt, dir / "xy.png");
  const Image img = load_png(dir / "xy.png");
  ASSERT_EQ(img.w, 640);
  ASSERT_EQ(img.h, 480);
  auto count = [&img](Rgb c) {
    std::size_t n = 0;
    for (int y = 0; y < img.h; ++y)
      for (int x = 0; x < img.w; ++x) n += img.at(x, y) == c ? 1 : 0;
    return n;
  };
  EXPECT_GT(count(c0), 500u);  // the rectangle outline, 2 px wide
  EXPECT_GT(count(c1), 40u);   // two markers (and the legend's)

  // A line with a NaN gap: the middle of the gap is not drawn.
  mfm::plot::Series whole{"", {0, 1, 2, 3}, {0, 0, 0, 0}, c1, true, false};
  mfm::plot::Series gap{"", {0, 1, 2, 3}, {0, 0, 0, 0}, c1, true, false};
  gap.y[1] = kNaN;
  gap.y[2] = kNaN;
  mfm::plot::XyPlotOptions plain;
  plain.width = 400;
  plain.height = 300;
  mfm::plot::save_xy_plot({whole}, plain, dir / "whole.png");
  mfm::plot::save_xy_plot({gap}, plain, dir / "gap.png");
  const Image iw = load_png(dir / "whole.png"), ig = load_png(dir / "gap.png");
  std::size_t nw = 0, ng = 0;
  for (int y = 0; y < iw.h; ++y)
    for (int x = 0; x < iw.w; ++x) {
      nw += iw.at(x, y) == c1 ? 1 : 0;
      ng += ig.at(x, y) == c1 ? 1 : 0;
    }
  EXPECT_GT(nw, 300u);
  EXPECT_LT(ng, nw / 10);  // only the two isolated end points remain
  EXPECT_GT(ng, 0u);
}

TEST(PlotFigures, XyPlotBadInputThrowsAndEmptyDataIsFine) {
  const fs::path dir = mfm::test::scratch_dir("plot_xy_bad");
  mfm::plot::Series bad{"bad", {1, 2, 3}, {1, 2}, mfm::plot::palette(0), true, false};
  EXPECT_THROW(mfm::plot::save_xy_plot({bad}, {}, dir / "bad.png"), std::invalid_argument);
  mfm::plot::XyPlotOptions tiny;
  tiny.width = 10;
  EXPECT_THROW(mfm::plot::save_xy_plot({}, tiny, dir / "bad.png"), std::invalid_argument);
  EXPECT_FALSE(fs::exists(dir / "bad.png"));
  mfm::plot::Series nan_only{"nan", {kNaN}, {kNaN}, mfm::plot::palette(1), true, true};
  mfm::plot::Series constant{"const", {1, 1}, {2, 2}, mfm::plot::palette(2), true, true};
  EXPECT_NO_THROW(mfm::plot::save_xy_plot({nan_only}, {}, dir / "nan.png"));
  EXPECT_NO_THROW(mfm::plot::save_xy_plot({constant}, {}, dir / "const.png"));
  EXPECT_EQ(load_png(dir / "nan.png").w, 1000);
}

}  // namespace
