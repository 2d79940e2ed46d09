// Small self-contained SVG plots for the reports (no dependencies): a 1-D histogram and a
// 2-D (joint) histogram drawn as a heat map, like the LCollision paper's Figures 4 and 5, and
// a line chart (accuracy against labels of active learning).
#pragma once
#include <array>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

namespace lcol {

struct Histogram {
  double lo = 0, hi = 1;       // range of the bins; values outside are clamped into the end bins
  std::vector<long long> counts;
  static Histogram of(const std::vector<double>& values, int bins, double lo, double hi);
  long long total() const;
};

struct Histogram2D {
  double xlo = 0, xhi = 1, ylo = 0, yhi = 1;
  int nx = 0, ny = 0;
  std::vector<long long> counts;  // ny rows of nx, row 0 = lowest y
  static Histogram2D of(const std::vector<double>& x, const std::vector<double>& y, int nx,
                        int ny, double xlo, double xhi, double ylo, double yhi);
  long long at(int ix, int iy) const { return counts[size_t(iy) * nx + ix]; }
  long long total() const;
};

// SVG documents (UTF-8 text) with axes, tick labels and a title.
std::string histogram_svg(const Histogram& h, const std::string& title, const std::string& xlabel);
std::string histogram2d_svg(const Histogram2D& h, const std::string& title,
                            const std::string& xlabel, const std::string& ylabel);

// One series of a line chart: points (x[i], y[i]) in the given order, joined by a polyline
// (solid, or dashed) unless `line` is false, each drawn as a marker (class "pt", with a
// tooltip "name: x, y"). Points with a non-finite coordinate are skipped (and break the line).
struct LineSeries {
  std::string name;
  std::string colour = "#4a7bd0";  // any SVG colour
  std::vector<double> x, y;        // equal lengths
  bool dashed = false;
  bool line = true;  // false: markers only
};

struct LinePlotOptions {
  std::string title, xlabel, ylabel;
  bool log_x = false;      // log10 x axis (every finite x must then be > 0); ticks at 1, 2, 5 x 10^k
  bool y_percent = false;  // y values are shares in [0, 1]; ticks read "97%"
  double ylo = NAN, yhi = NAN;  // y range; NaN: the data's range (with the references), padded 5%
  std::vector<std::pair<double, std::string>> references;  // dotted horizontal lines (y, label)
};

// An SVG line chart with axes, ticks, the reference lines and a legend below the plot (one
// entry per series, in order). Throws InvalidArgument when x and y of a series differ in
// length, or a finite x is <= 0 on a log axis. A chart without finite points is an empty frame.
std::string line_plot_svg(const std::vector<LineSeries>& series, const LinePlotOptions& options);

// A matrix drawn as a grid of coloured cells (e.g. body-region pairs): values rows x cols,
// row-major, row 0 at the top, column 0 at the left. A cell's colour runs from `low` at lo to
// `high` at hi (values clamped into [lo, hi]; sqrt-scaled with `sqrt_scale`, so that small
// values stay visible); NaN cells are left blank. Each drawn cell is a <rect class="cell">
// with a tooltip: tooltips[i] when given (rows x cols strings), else its value. Row and column
// indices are written every `tick_every` cells; a colour bar with lo and hi is drawn beside.
struct HeatmapOptions {
  std::string title, xlabel, ylabel;
  double lo = 0, hi = 1;
  bool percent = false;     // the colour bar reads lo and hi as percentages
  bool sqrt_scale = false;
  std::string low = "#ffffff", high = "#1f4e9c";  // #rrggbb
  int tick_every = 0;       // 0: about 8 labels per axis
  std::vector<std::string> tooltips;
};
// InvalidArgument for rows or cols < 1, values (or non-empty tooltips) not rows x cols,
// !(hi > lo), or a colour that is not #rrggbb.
std::string heatmap_svg(const std::vector<double>& values, int rows, int cols, const HeatmapOptions& options);

// The golden-angle palette: the fully saturated colour of hue frac(0.618034 k) for index
// k >= 0, rgb in [0, 1] (the domains of `lcollision domains` and the report's legends).
std::array<float, 3> golden_hue(int k);

// Writes text to PATH.tmp and renames it to PATH; throws IoError.
void write_text_atomic(const std::string& path, const std::string& text);

}  // namespace lcol
