#pragma once
// A small vector canvas in world coordinates (metres), saved as PNG or SVG.
// Drawing goes to a cairo recording surface, so one figure can be written in
// either format, atomically.

#include <Eigen/Core>

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace intentloop {

struct Rgba {
  double r = 0, g = 0, b = 0, a = 1;
};

class Figure {
 public:
  /// A figure showing the world rectangle [lo, hi], scaled so its longer side is
  /// `long_side_px` pixels.
  Figure(Eigen::Vector2d lo, Eigen::Vector2d hi, int long_side_px = 1600);
  ~Figure();
  Figure(const Figure&) = delete;
  Figure& operator=(const Figure&) = delete;

  /// Metres per pixel; handy for sizing marks that should look the same at any scale.
  double metres_per_pixel() const;

  void polyline(const std::vector<Eigen::Vector2d>& points, Rgba colour, double width_px, bool round_caps = true);
  /// A polyline whose stroke is `width_m` wide in world units (at least 1 px).
  void band(const std::vector<Eigen::Vector2d>& points, Rgba colour, double width_m);
  void arrow_head(Eigen::Vector2d tip, double heading_rad, double size_px, Rgba colour);
  void dot(Eigen::Vector2d centre, double radius_px, Rgba fill, Rgba outline = {0, 0, 0, 0});
  void star(Eigen::Vector2d centre, double radius_px, Rgba fill, Rgba outline = {0, 0, 0, 0.8});
  /// An oriented box (an agent), heading in radians.
  void box(Eigen::Vector2d centre, double heading_rad, double length_m, double width_m, Rgba fill, Rgba outline);
  /// Text at a pixel position from the top-left corner.
  void label_px(double x_px, double y_px, const std::string& text, double size_px = 14, Rgba colour = {0, 0, 0, 1});
  /// A legend box in the top-left corner.
  void legend(const std::vector<std::pair<std::string, Rgba>>& entries);
  /// A scale bar in the bottom-left corner.
  void scale_bar();

  /// The figure as packed 8-bit RGB rows (a video frame), cropped to an even
  /// width and height; `width_px` and `height_px` receive them.
  std::string rgb24(int& width_px, int& height_px) const;

  /// Writes PNG or SVG by the extension of `path` (atomically). Throws on another extension.
  void save(const std::filesystem::path& path) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace intentloop
