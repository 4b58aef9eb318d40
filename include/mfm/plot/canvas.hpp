#pragma once
/// @file plot/canvas.hpp
/// An RGB raster canvas for the evaluation figures: filled rectangles, lines with a thickness,
/// polylines, markers, bitmap text (stb_easy_font) and atomic PNG output (stb_image_write).
///
/// Pixel coordinates: x to the right, y downwards, pixel (x, y) is centred on the integer point
/// (x, y). Every drawing call is clipped to the canvas and to the clip rectangle (set_clip), so
/// coordinates far outside the image (or NaN / infinite ones, which are skipped) are harmless.

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace mfm::plot {

/// An 8-bit sRGB colour.
struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
};

/// Exact equality of two colours.
constexpr bool operator==(Rgb a, Rgb c) { return a.r == c.r && a.g == c.g && a.b == c.b; }
/// Exact inequality of two colours.
constexpr bool operator!=(Rgb a, Rgb c) { return !(a == c); }

/// Marker shapes for Canvas::marker.
enum class Marker { circle, square, cross };

/// Horizontal anchor of a text box relative to the given point.
enum class HAlign { left, center, right };
/// Vertical anchor of a text box relative to the given point (middle: centre of the cap height).
enum class VAlign { top, middle, bottom };

/// How Canvas::text places and sizes text.
struct TextStyle {
  int scale = 2;                ///< pixels per font unit; 1 is the 7 px-high stb_easy_font, 2 reads well
  HAlign halign = HAlign::left;
  VAlign valign = VAlign::top;
  bool vertical = false;        ///< rotated 90 degrees counter-clockwise (reads bottom to top)
};

/// An RGB raster image with simple drawing primitives.
class Canvas {
 public:
  /// A width_px x height_px canvas filled with `background`. Throws std::invalid_argument if a size
  /// is not positive or the image would exceed 2^28 pixels.
  Canvas(int width_px, int height_px, Rgb background = Rgb{255, 255, 255});

  int width() const { return width_px_; }
  int height() const { return height_px_; }

  /// The colour of pixel (x, y). Throws std::out_of_range outside the canvas.
  Rgb pixel(int x_px, int y_px) const;
  /// Sets one pixel (ignored outside the canvas or the clip rectangle).
  void set_pixel(int x_px, int y_px, Rgb color);
  /// Row-major packed RGB bytes, 3 per pixel, width*height*3 in all.
  const std::vector<std::uint8_t>& rgb_bytes() const { return rgb_; }

  /// Restricts drawing to the pixels x0..x1, y0..y1 (inclusive; intersected with the canvas).
  void set_clip(int x0_px, int y0_px, int x1_px, int y1_px);
  /// Removes the clip rectangle (drawing is limited to the canvas only).
  void reset_clip();

  /// Fills the whole canvas (ignores the clip rectangle).
  void fill(Rgb color);
  /// Fills the rectangle of w x h pixels whose top-left pixel is (x, y).
  void fill_rect(int x_px, int y_px, int w_px, int h_px, Rgb color);
  /// Draws the outline of the rectangle of w x h pixels whose top-left pixel is (x, y).
  void rect_outline(int x_px, int y_px, int w_px, int h_px, Rgb color, int thickness_px = 1);

  /// A straight line from (x0, y0) to (x1, y1), both ends included (Bresenham), `thickness_px`
  /// wide with round caps. Endpoints are rounded to the nearest pixel.
  void line(double x0_px, double y0_px, double x1_px, double y1_px, Rgb color, int thickness_px = 1);
  /// Joins consecutive points; a NaN in x or y breaks the line there (the next finite point starts
  /// a new piece). Throws std::invalid_argument if the lengths differ.
  void polyline(const std::vector<double>& x_px, const std::vector<double>& y_px, Rgb color,
                int thickness_px = 1);
  /// A filled marker of `size_px` diameter (or side) centred on (x, y).
  void marker(double x_px, double y_px, Marker shape, int size_px, Rgb color);

  /// Draws `text` (ASCII; '\n' starts a new line; "µ" is drawn as "u", "°" as "deg", other
  /// characters as '?') anchored at (x, y) as `style` says.
  void text(int x_px, int y_px, const std::string& text, Rgb color, const TextStyle& style = {});
  /// Width in pixels of `text` drawn unrotated at `scale` (the widest line).
  static int text_width(const std::string& text, int scale);
  /// Height in pixels of `text` drawn unrotated at `scale` (including descenders).
  static int text_height(const std::string& text, int scale);

  /// The image as PNG file content. Throws std::runtime_error if encoding fails.
  std::string encode_png() const;
  /// Writes the image as a PNG file, atomically (never a partial file). Throws std::runtime_error.
  void save_png(const std::filesystem::path& png) const;

 private:
  void stamp(int x_px, int y_px, int thickness_px, Rgb color);
  int width_px_;
  int height_px_;
  std::vector<std::uint8_t> rgb_;
  int clip_x0_ = 0, clip_y0_ = 0, clip_x1_ = 0, clip_y1_ = 0;  // inclusive
};

}  // namespace mfm::plot
