// Small self-contained SVG plots for the reports (no dependencies): a 1-D histogram and a
// 2-D (joint) histogram drawn as a heat map, like the LCollision paper's Figures 4 and 5.
#pragma once
#include <string>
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

// Writes text to PATH.tmp and renames it to PATH; throws IoError.
void write_text_atomic(const std::string& path, const std::string& text);

}  // namespace lcol
