#include "sim/viz/figure.hpp"

#include <cairo-svg.h>
#include <cairo.h>

#include <cmath>
#include <cstdint>
#include <numbers>
#include <stdexcept>

#include "common/atomic_file.hpp"

namespace intentloop {

struct Figure::Impl {
  Eigen::Vector2d lo, hi;
  double scale = 1.0;  // pixels per metre
  int width_px = 0, height_px = 0;
  cairo_surface_t* surface = nullptr;
  cairo_t* cr = nullptr;

  double px_x(double x) const { return (x - lo.x()) * scale; }
  double px_y(double y) const { return (hi.y() - y) * scale; }  // y up in the world, down on screen
  void set(Rgba c) const { cairo_set_source_rgba(cr, c.r, c.g, c.b, c.a); }
  void path(const std::vector<Eigen::Vector2d>& points) const {
    cairo_new_path(cr);
    for (std::size_t i = 0; i < points.size(); ++i) {
      if (i == 0) cairo_move_to(cr, px_x(points[i].x()), px_y(points[i].y()));
      else cairo_line_to(cr, px_x(points[i].x()), px_y(points[i].y()));
    }
  }
};

Figure::Figure(Eigen::Vector2d lo, Eigen::Vector2d hi, int long_side_px) : impl_(std::make_unique<Impl>()) {
  const Eigen::Vector2d extent = (hi - lo).cwiseMax(Eigen::Vector2d(1.0, 1.0));
  const double margin = 0.03 * extent.maxCoeff();
  impl_->lo = lo - Eigen::Vector2d::Constant(margin);
  impl_->hi = lo + extent + Eigen::Vector2d::Constant(margin);
  const Eigen::Vector2d padded = impl_->hi - impl_->lo;
  impl_->scale = long_side_px / padded.maxCoeff();
  impl_->width_px = static_cast<int>(std::ceil(padded.x() * impl_->scale));
  impl_->height_px = static_cast<int>(std::ceil(padded.y() * impl_->scale));
  cairo_rectangle_t extents{0, 0, static_cast<double>(impl_->width_px), static_cast<double>(impl_->height_px)};
  impl_->surface = cairo_recording_surface_create(CAIRO_CONTENT_COLOR_ALPHA, &extents);
  impl_->cr = cairo_create(impl_->surface);
  cairo_set_source_rgb(impl_->cr, 1, 1, 1);
  cairo_paint(impl_->cr);
  cairo_set_line_join(impl_->cr, CAIRO_LINE_JOIN_ROUND);
}

Figure::~Figure() {
  cairo_destroy(impl_->cr);
  cairo_surface_destroy(impl_->surface);
}

double Figure::metres_per_pixel() const { return 1.0 / impl_->scale; }

void Figure::polyline(const std::vector<Eigen::Vector2d>& points, Rgba colour, double width_px, bool round_caps) {
  if (points.size() < 2) return;
  impl_->path(points);
  impl_->set(colour);
  cairo_set_line_width(impl_->cr, width_px);
  cairo_set_line_cap(impl_->cr, round_caps ? CAIRO_LINE_CAP_ROUND : CAIRO_LINE_CAP_BUTT);
  cairo_stroke(impl_->cr);
}

void Figure::band(const std::vector<Eigen::Vector2d>& points, Rgba colour, double width_m) {
  polyline(points, colour, std::max(1.0, width_m * impl_->scale), false);
}

void Figure::arrow_head(Eigen::Vector2d tip, double heading_rad, double size_px, Rgba colour) {
  cairo_t* cr = impl_->cr;
  // Screen y points down, so the screen angle is the negated world heading.
  const double a = -heading_rad;
  const double x = impl_->px_x(tip.x()), y = impl_->px_y(tip.y());
  const double spread = 2.6;
  cairo_new_path(cr);
  cairo_move_to(cr, x, y);
  cairo_line_to(cr, x + size_px * std::cos(a + spread), y + size_px * std::sin(a + spread));
  cairo_line_to(cr, x + size_px * std::cos(a - spread), y + size_px * std::sin(a - spread));
  cairo_close_path(cr);
  impl_->set(colour);
  cairo_fill(cr);
}

void Figure::dot(Eigen::Vector2d centre, double radius_px, Rgba fill, Rgba outline) {
  cairo_t* cr = impl_->cr;
  cairo_new_path(cr);
  cairo_arc(cr, impl_->px_x(centre.x()), impl_->px_y(centre.y()), radius_px, 0, 2 * std::numbers::pi);
  impl_->set(fill);
  cairo_fill_preserve(cr);
  impl_->set(outline);
  cairo_set_line_width(cr, 1.0);
  cairo_stroke(cr);
}

void Figure::star(Eigen::Vector2d centre, double radius_px, Rgba fill, Rgba outline) {
  cairo_t* cr = impl_->cr;
  const double cx = impl_->px_x(centre.x()), cy = impl_->px_y(centre.y());
  cairo_new_path(cr);
  for (int i = 0; i < 10; ++i) {
    const double r = i % 2 == 0 ? radius_px : 0.45 * radius_px;
    const double a = -std::numbers::pi / 2 + i * std::numbers::pi / 5;
    if (i == 0) cairo_move_to(cr, cx + r * std::cos(a), cy + r * std::sin(a));
    else cairo_line_to(cr, cx + r * std::cos(a), cy + r * std::sin(a));
  }
  cairo_close_path(cr);
  impl_->set(fill);
  cairo_fill_preserve(cr);
  impl_->set(outline);
  cairo_set_line_width(cr, 0.8);
  cairo_stroke(cr);
}

void Figure::box(Eigen::Vector2d centre, double heading_rad, double length_m, double width_m, Rgba fill, Rgba outline) {
  const Eigen::Vector2d f(std::cos(heading_rad), std::sin(heading_rad));
  const Eigen::Vector2d l(-f.y(), f.x());
  const Eigen::Vector2d hl = 0.5 * length_m * f, hw = 0.5 * width_m * l;
  const std::vector<Eigen::Vector2d> corners = {centre + hl + hw, centre - hl + hw, centre - hl - hw, centre + hl - hw};
  impl_->path(corners);
  cairo_close_path(impl_->cr);
  impl_->set(fill);
  cairo_fill_preserve(impl_->cr);
  impl_->set(outline);
  cairo_set_line_width(impl_->cr, 1.5);
  cairo_stroke(impl_->cr);
}

void Figure::label_px(double x_px, double y_px, const std::string& text, double size_px, Rgba colour) {
  cairo_t* cr = impl_->cr;
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size_px);
  impl_->set(colour);
  cairo_move_to(cr, x_px, y_px);
  cairo_show_text(cr, text.c_str());
}

void Figure::legend(const std::vector<std::pair<std::string, Rgba>>& entries) {
  cairo_t* cr = impl_->cr;
  const double row = 20, pad = 8;
  cairo_rectangle(cr, pad, pad, 230, pad + row * static_cast<double>(entries.size()));
  cairo_set_source_rgba(cr, 1, 1, 1, 0.85);
  cairo_fill_preserve(cr);
  cairo_set_source_rgba(cr, 0, 0, 0, 0.4);
  cairo_set_line_width(cr, 1);
  cairo_stroke(cr);
  for (std::size_t i = 0; i < entries.size(); ++i) {
    const double y = pad + row * static_cast<double>(i) + row * 0.5 + 4;
    cairo_rectangle(cr, 2 * pad, y - 6, 18, 12);
    impl_->set(entries[i].second);
    cairo_fill(cr);
    label_px(2 * pad + 26, y + 5, entries[i].first, 13);
  }
}

void Figure::scale_bar() {
  // A round length near a fifth of the figure width.
  const double target_m = 0.2 * impl_->width_px / impl_->scale;
  const double magnitude = std::pow(10.0, std::floor(std::log10(target_m)));
  double length_m = magnitude;
  for (double f : {2.0, 5.0, 10.0}) {
    if (magnitude * f <= target_m) length_m = magnitude * f;
  }
  const double x0 = 16, y0 = impl_->height_px - 16.0;
  cairo_t* cr = impl_->cr;
  cairo_set_source_rgb(cr, 0, 0, 0);
  cairo_set_line_width(cr, 3);
  cairo_move_to(cr, x0, y0);
  cairo_line_to(cr, x0 + length_m * impl_->scale, y0);
  cairo_stroke(cr);
  label_px(x0, y0 - 6, std::to_string(static_cast<long>(length_m)) + " m", 13);
}

std::string Figure::rgb24(int& width_px, int& height_px) const {
  width_px = impl_->width_px & ~1;  // yuv420p needs even sides
  height_px = impl_->height_px & ~1;
  cairo_surface_t* image = cairo_image_surface_create(CAIRO_FORMAT_RGB24, width_px, height_px);
  cairo_t* cr = cairo_create(image);
  cairo_set_source_surface(cr, impl_->surface, 0, 0);
  cairo_paint(cr);
  cairo_destroy(cr);
  cairo_surface_flush(image);
  const unsigned char* data = cairo_image_surface_get_data(image);
  const int stride = cairo_image_surface_get_stride(image);
  std::string rgb(static_cast<std::size_t>(width_px) * static_cast<std::size_t>(height_px) * 3, '\0');
  std::size_t o = 0;
  for (int y = 0; y < height_px; ++y) {
    const auto* row = reinterpret_cast<const std::uint32_t*>(data + static_cast<std::ptrdiff_t>(y) * stride);
    for (int x = 0; x < width_px; ++x) {
      const std::uint32_t px = row[x];  // native-endian xRGB
      rgb[o++] = static_cast<char>((px >> 16) & 0xff);
      rgb[o++] = static_cast<char>((px >> 8) & 0xff);
      rgb[o++] = static_cast<char>(px & 0xff);
    }
  }
  cairo_surface_destroy(image);
  return rgb;
}

void Figure::save(const std::filesystem::path& path) const {
  const std::string ext = path.extension().string();
  if (ext != ".png" && ext != ".svg") {
    throw std::runtime_error(path.string() + ": unsupported figure format '" + ext + "' (use .png or .svg)");
  }
  write_atomically(path, [&](const std::filesystem::path& tmp) {
    cairo_surface_t* out = ext == ".png"
                               ? cairo_image_surface_create(CAIRO_FORMAT_ARGB32, impl_->width_px, impl_->height_px)
                               : cairo_svg_surface_create(tmp.c_str(), impl_->width_px, impl_->height_px);
    cairo_t* cr = cairo_create(out);
    cairo_set_source_surface(cr, impl_->surface, 0, 0);
    cairo_paint(cr);
    cairo_destroy(cr);
    cairo_status_t status = CAIRO_STATUS_SUCCESS;
    if (ext == ".png") status = cairo_surface_write_to_png(out, tmp.c_str());
    cairo_surface_finish(out);
    if (status == CAIRO_STATUS_SUCCESS) status = cairo_surface_status(out);
    cairo_surface_destroy(out);
    if (status != CAIRO_STATUS_SUCCESS) {
      throw std::runtime_error(path.string() + ": cannot write figure: " + cairo_status_to_string(status));
    }
  });
}

}  // namespace intentloop
