#include "mfm/plot/canvas.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <stdexcept>

#include "mfm/io/text_file.hpp"

// The stb headers are C with their own style; keep their warnings out of this file's build.
// stb_image_write's functions are made static so they cannot clash with another copy elsewhere.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wsign-conversion"
#pragma GCC diagnostic ignored "-Wshadow"
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wunused-parameter"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wpedantic"
#pragma GCC diagnostic ignored "-Wold-style-cast"
#pragma GCC diagnostic ignored "-Wcast-qual"
#pragma GCC diagnostic ignored "-Wimplicit-fallthrough"
#pragma GCC diagnostic ignored "-Wdouble-promotion"
#if !defined(__clang__)  // a GCC-only warning
#pragma GCC diagnostic ignored "-Wuseless-cast"
#endif
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#define STBI_WRITE_NO_STDIO
#include <stb/stb_image_write.h>
#include <stb/stb_easy_font.h>  // header-only: every function is static, no implementation macro
#pragma GCC diagnostic pop

namespace mfm::plot {

namespace {

constexpr int kFontLineHeight = 12;  // stb_easy_font advances 12 units per '\n'
constexpr int kFontCapHeight = 7;    // digits and capitals span units 0..7
constexpr int kFontDescent = 9;      // descenders reach unit 9

/// Maps the text to what stb_easy_font can draw: printable ASCII and '\n'.
std::string sanitize(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const auto c = static_cast<unsigned char>(text[i]);
    if (c == '\n' || (c >= 32 && c <= 126)) {
      out += static_cast<char>(c);
      continue;
    }
    if (c == 0xC2 && i + 1 < text.size()) {
      const auto d = static_cast<unsigned char>(text[i + 1]);
      if (d == 0xB5) {  // U+00B5 micro sign
        out += 'u';
        ++i;
        continue;
      }
      if (d == 0xB0) {  // U+00B0 degree sign
        out += "deg";
        ++i;
        continue;
      }
    }
    if (c == 0xCE && i + 1 < text.size() && static_cast<unsigned char>(text[i + 1]) == 0xBC) {
      out += 'u';  // U+03BC Greek mu
      ++i;
      continue;
    }
    if (c >= 0xC0) {  // lead byte of another UTF-8 sequence: one '?', skip its continuation bytes
      out += '?';
      while (i + 1 < text.size() && (static_cast<unsigned char>(text[i + 1]) & 0xC0) == 0x80) ++i;
      continue;
    }
    out += '?';
  }
  return out;
}

int count_lines(const std::string& s) {
  return 1 + static_cast<int>(std::count(s.begin(), s.end(), '\n'));
}

/// Liang-Barsky: clips the segment to [xmin, xmax] x [ymin, ymax]; false if nothing is left.
bool clip_segment(double& x0, double& y0, double& x1, double& y1, double xmin, double ymin,
                  double xmax, double ymax) {
  double t0 = 0.0, t1 = 1.0;
  const double dx = x1 - x0, dy = y1 - y0;
  const double p[4] = {-dx, dx, -dy, dy};
  const double q[4] = {x0 - xmin, xmax - x0, y0 - ymin, ymax - y0};
  for (int i = 0; i < 4; ++i) {
    if (p[i] == 0.0) {
      if (q[i] < 0.0) return false;
      continue;
    }
    const double t = q[i] / p[i];
    if (p[i] < 0.0) {
      if (t > t1) return false;
      t0 = std::max(t0, t);
    } else {
      if (t < t0) return false;
      t1 = std::min(t1, t);
    }
  }
  const double ax = x0, ay = y0;
  x0 = ax + t0 * dx;
  y0 = ay + t0 * dy;
  x1 = ax + t1 * dx;
  y1 = ay + t1 * dy;
  return true;
}

void append_png(void* context, void* data, int size) {
  static_cast<std::string*>(context)->append(static_cast<const char*>(data),
                                             static_cast<std::size_t>(size));
}

}  // namespace

Canvas::Canvas(int width_px, int height_px, Rgb background)
    : width_px_(width_px), height_px_(height_px) {
  if (width_px <= 0 || height_px <= 0)
    throw std::invalid_argument("plot canvas: size must be positive, got " +
                                std::to_string(width_px) + " x " + std::to_string(height_px));
  if (static_cast<long long>(width_px) * height_px > (1LL << 28))
    throw std::invalid_argument("plot canvas: " + std::to_string(width_px) + " x " +
                                std::to_string(height_px) + " pixels is too large");
  rgb_.resize(static_cast<std::size_t>(width_px) * static_cast<std::size_t>(height_px) * 3);
  reset_clip();
  fill(background);
}

Rgb Canvas::pixel(int x_px, int y_px) const {
  if (x_px < 0 || y_px < 0 || x_px >= width_px_ || y_px >= height_px_)
    throw std::out_of_range("plot canvas: pixel (" + std::to_string(x_px) + ", " +
                            std::to_string(y_px) + ") is outside the " + std::to_string(width_px_) +
                            " x " + std::to_string(height_px_) + " canvas");
  const std::size_t i = (static_cast<std::size_t>(y_px) * static_cast<std::size_t>(width_px_) +
                         static_cast<std::size_t>(x_px)) * 3;
  return Rgb{rgb_[i], rgb_[i + 1], rgb_[i + 2]};
}

void Canvas::set_pixel(int x_px, int y_px, Rgb color) {
  if (x_px < clip_x0_ || x_px > clip_x1_ || y_px < clip_y0_ || y_px > clip_y1_) return;
  const std::size_t i = (static_cast<std::size_t>(y_px) * static_cast<std::size_t>(width_px_) +
                         static_cast<std::size_t>(x_px)) * 3;
  rgb_[i] = color.r;
  rgb_[i + 1] = color.g;
  rgb_[i + 2] = color.b;
}

void Canvas::set_clip(int x0_px, int y0_px, int x1_px, int y1_px) {
  clip_x0_ = std::max(0, std::min(x0_px, x1_px));
  clip_y0_ = std::max(0, std::min(y0_px, y1_px));
  clip_x1_ = std::min(width_px_ - 1, std::max(x0_px, x1_px));
  clip_y1_ = std::min(height_px_ - 1, std::max(y0_px, y1_px));
}

void Canvas::reset_clip() {
  clip_x0_ = 0;
  clip_y0_ = 0;
  clip_x1_ = width_px_ - 1;
  clip_y1_ = height_px_ - 1;
}

void Canvas::fill(Rgb color) {
  for (std::size_t i = 0; i < rgb_.size(); i += 3) {
    rgb_[i] = color.r;
    rgb_[i + 1] = color.g;
    rgb_[i + 2] = color.b;
  }
}

void Canvas::fill_rect(int x_px, int y_px, int w_px, int h_px, Rgb color) {
  if (w_px <= 0 || h_px <= 0) return;
  const long long xa = std::max<long long>(x_px, clip_x0_);
  const long long ya = std::max<long long>(y_px, clip_y0_);
  const long long xb = std::min<long long>(static_cast<long long>(x_px) + w_px - 1, clip_x1_);
  const long long yb = std::min<long long>(static_cast<long long>(y_px) + h_px - 1, clip_y1_);
  for (long long y = ya; y <= yb; ++y)
    for (long long x = xa; x <= xb; ++x) set_pixel(static_cast<int>(x), static_cast<int>(y), color);
}

void Canvas::rect_outline(int x_px, int y_px, int w_px, int h_px, Rgb color, int thickness_px) {
  if (w_px <= 0 || h_px <= 0) return;
  const int t = std::max(1, std::min({thickness_px, (w_px + 1) / 2, (h_px + 1) / 2}));
  fill_rect(x_px, y_px, w_px, t, color);
  fill_rect(x_px, y_px + h_px - t, w_px, t, color);
  fill_rect(x_px, y_px, t, h_px, color);
  fill_rect(x_px + w_px - t, y_px, t, h_px, color);
}

void Canvas::stamp(int x_px, int y_px, int thickness_px, Rgb color) {
  if (thickness_px <= 1) {
    set_pixel(x_px, y_px, color);
    return;
  }
  // A disc of diameter `thickness_px` covering exactly thickness_px pixels across.
  const int lo = -(thickness_px - 1) / 2;
  const int hi = lo + thickness_px - 1;
  const double c = 0.5 * (lo + hi);
  const double r2 = 0.25 * thickness_px * thickness_px;
  for (int dy = lo; dy <= hi; ++dy)
    for (int dx = lo; dx <= hi; ++dx)
      if ((dx - c) * (dx - c) + (dy - c) * (dy - c) <= r2) set_pixel(x_px + dx, y_px + dy, color);
}

void Canvas::line(double x0_px, double y0_px, double x1_px, double y1_px, Rgb color,
                  int thickness_px) {
  if (!std::isfinite(x0_px) || !std::isfinite(y0_px) || !std::isfinite(x1_px) ||
      !std::isfinite(y1_px))
    return;
  const int t = std::max(1, thickness_px);
  const double pad = t + 1.0;
  if (!clip_segment(x0_px, y0_px, x1_px, y1_px, clip_x0_ - pad, clip_y0_ - pad, clip_x1_ + pad,
                    clip_y1_ + pad))
    return;
  int x0 = static_cast<int>(std::lround(x0_px)), y0 = static_cast<int>(std::lround(y0_px));
  const int x1 = static_cast<int>(std::lround(x1_px)), y1 = static_cast<int>(std::lround(y1_px));
  const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
  const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
  int err = dx + dy;
  for (;;) {
    stamp(x0, y0, t, color);
    if (x0 == x1 && y0 == y1) break;
    const int e2 = 2 * err;
    if (e2 >= dy) {
      err += dy;
      x0 += sx;
    }
    if (e2 <= dx) {
      err += dx;
      y0 += sy;
    }
  }
}

void Canvas::polyline(const std::vector<double>& x_px, const std::vector<double>& y_px, Rgb color,
                      int thickness_px) {
  if (x_px.size() != y_px.size())
    throw std::invalid_argument("plot canvas: polyline has " + std::to_string(x_px.size()) +
                                " x values but " + std::to_string(y_px.size()) + " y values");
  bool have_prev = false;
  double px = 0, py = 0;
  for (std::size_t i = 0; i < x_px.size(); ++i) {
    if (!std::isfinite(x_px[i]) || !std::isfinite(y_px[i])) {
      have_prev = false;
      continue;
    }
    if (have_prev) {
      line(px, py, x_px[i], y_px[i], color, thickness_px);
    } else if (i + 1 >= x_px.size() || !std::isfinite(x_px[i + 1]) || !std::isfinite(y_px[i + 1])) {
      line(x_px[i], y_px[i], x_px[i], y_px[i], color, thickness_px);  // an isolated point
    }
    px = x_px[i];
    py = y_px[i];
    have_prev = true;
  }
}

void Canvas::marker(double x_px, double y_px, Marker shape, int size_px, Rgb color) {
  if (!std::isfinite(x_px) || !std::isfinite(y_px)) return;
  if (x_px < clip_x0_ - size_px || x_px > clip_x1_ + size_px || y_px < clip_y0_ - size_px ||
      y_px > clip_y1_ + size_px)
    return;
  const int s = std::max(1, size_px);
  const int cx = static_cast<int>(std::lround(x_px)), cy = static_cast<int>(std::lround(y_px));
  switch (shape) {
    case Marker::circle:
      stamp(cx, cy, s, color);
      break;
    case Marker::square:
      fill_rect(cx - (s - 1) / 2, cy - (s - 1) / 2, s, s, color);
      break;
    case Marker::cross: {
      const int h = (s - 1) / 2;
      const int t = std::max(1, s / 4);
      line(cx - h, cy - h, cx + h, cy + h, color, t);
      line(cx - h, cy + h, cx + h, cy - h, color, t);
      break;
    }
  }
}

int Canvas::text_width(const std::string& text, int scale) {
  std::string s = sanitize(text);
  return stb_easy_font_width(s.data()) * std::max(1, scale);
}

int Canvas::text_height(const std::string& text, int scale) {
  const std::string s = sanitize(text);
  return ((count_lines(s) - 1) * kFontLineHeight + kFontDescent) * std::max(1, scale);
}

void Canvas::text(int x_px, int y_px, const std::string& text, Rgb color, const TextStyle& style) {
  std::string s = sanitize(text);
  if (s.empty()) return;
  const int scale = std::max(1, style.scale);
  // Font units: u to the right along the text, v downwards; stb_easy_font gives axis-aligned quads.
  const int lines = count_lines(s);
  const int len_u = stb_easy_font_width(s.data());
  const int box_v = (lines - 1) * kFontLineHeight + kFontDescent;
  const int mid_v2 = (lines - 1) * kFontLineHeight + kFontCapHeight;  // twice the middle
  // Extent of the drawn box on screen, along x and y.
  const int ext_x = (style.vertical ? box_v : len_u) * scale;
  const int ext_y = (style.vertical ? len_u : box_v) * scale;
  int left = x_px, top = y_px;
  if (style.halign == HAlign::center) left -= style.vertical ? mid_v2 * scale / 2 : ext_x / 2;
  if (style.halign == HAlign::right) left -= ext_x;
  if (style.valign == VAlign::middle) top -= style.vertical ? ext_y / 2 : mid_v2 * scale / 2;
  if (style.valign == VAlign::bottom) top -= ext_y;

  // At most 11 quads (64 bytes each) per character; float storage keeps the vertices aligned.
  std::vector<float> buf(s.size() * 12 * 16 + 16);
  const int quads = stb_easy_font_print(0.f, 0.f, s.data(), nullptr, buf.data(),
                                        static_cast<int>(buf.size() * sizeof(float)));
  for (int q = 0; q < quads; ++q) {
    const float* v = buf.data() + static_cast<std::size_t>(q) * 16;  // 4 vertices of 4 floats
    const int u0 = static_cast<int>(std::lround(v[0])), v0 = static_cast<int>(std::lround(v[1]));
    const int u1 = static_cast<int>(std::lround(v[8])), v1 = static_cast<int>(std::lround(v[9]));
    if (!style.vertical) {
      fill_rect(left + u0 * scale, top + v0 * scale, (u1 - u0) * scale, (v1 - v0) * scale, color);
    } else {
      // Counter-clockwise rotation: u runs up the screen from the bottom of the box, v to the right.
      fill_rect(left + v0 * scale, top + ext_y - u1 * scale, (v1 - v0) * scale, (u1 - u0) * scale,
                color);
    }
  }
}

std::string Canvas::encode_png() const {
  std::string out;
  const int ok = stbi_write_png_to_func(append_png, &out, width_px_, height_px_, 3, rgb_.data(),
                                        width_px_ * 3);
  if (!ok || out.empty()) throw std::runtime_error("plot canvas: PNG encoding failed");
  return out;
}

void Canvas::save_png(const std::filesystem::path& png) const {
  io::write_file_atomic(png, encode_png());
}

}  // namespace mfm::plot
