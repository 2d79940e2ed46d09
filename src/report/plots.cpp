#include "report/plots.h"
#include "mesh/atomic_file.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "mesh/errors.h"

namespace lcol {

namespace {

int bin_of(double v, double lo, double hi, int n) {
  if (!(hi > lo)) return 0;
  const int b = int(std::floor((v - lo) / (hi - lo) * n));
  return std::clamp(b, 0, n - 1);
}

std::string num(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

std::string escape(const std::string& s) {
  std::string o;
  for (char c : s) {
    if (c == '<') o += "&lt;";
    else if (c == '>') o += "&gt;";
    else if (c == '&') o += "&amp;";
    else if (c == '"') o += "&quot;";
    else o += c;
  }
  return o;
}

// Plot area and the shared frame: title, axes with 5 ticks each.
struct Frame {
  double W = 520, H = 360, L = 70, R = 20, T = 40, B = 55;
  double x0() const { return L; }
  double x1() const { return W - R; }
  double y0() const { return H - B; }
  double y1() const { return T; }
};

void header(std::ostringstream& o, const Frame& f, const std::string& title) {
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << f.W << "\" height=\"" << f.H
    << "\" viewBox=\"0 0 " << f.W << ' ' << f.H << "\" font-family=\"sans-serif\" font-size=\"12\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n"
    << "<text x=\"" << f.W / 2 << "\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">"
    << escape(title) << "</text>\n";
}

void axes(std::ostringstream& o, const Frame& f, double xlo, double xhi, double ylo, double yhi,
          const std::string& xlabel, const std::string& ylabel) {
  o << "<line x1=\"" << f.x0() << "\" y1=\"" << f.y0() << "\" x2=\"" << f.x1() << "\" y2=\""
    << f.y0() << "\" stroke=\"black\"/>\n"
    << "<line x1=\"" << f.x0() << "\" y1=\"" << f.y0() << "\" x2=\"" << f.x0() << "\" y2=\""
    << f.y1() << "\" stroke=\"black\"/>\n";
  for (int k = 0; k <= 4; ++k) {
    const double t = k / 4.0;
    const double x = f.x0() + t * (f.x1() - f.x0()), y = f.y0() - t * (f.y0() - f.y1());
    o << "<text x=\"" << x << "\" y=\"" << f.y0() + 16 << "\" text-anchor=\"middle\">"
      << num(xlo + t * (xhi - xlo)) << "</text>\n"
      << "<text x=\"" << f.x0() - 6 << "\" y=\"" << y + 4 << "\" text-anchor=\"end\">"
      << num(ylo + t * (yhi - ylo)) << "</text>\n";
  }
  o << "<text x=\"" << (f.x0() + f.x1()) / 2 << "\" y=\"" << f.H - 12
    << "\" text-anchor=\"middle\">" << escape(xlabel) << "</text>\n"
    << "<text transform=\"translate(16 " << (f.y0() + f.y1()) / 2
    << ") rotate(-90)\" text-anchor=\"middle\">" << escape(ylabel) << "</text>\n";
}

}  // namespace

Histogram Histogram::of(const std::vector<double>& values, int bins, double lo, double hi) {
  if (bins < 1) throw InvalidArgument("histogram: bins must be positive");
  Histogram h;
  h.lo = lo, h.hi = hi;
  h.counts.assign(size_t(bins), 0);
  for (double v : values)
    if (std::isfinite(v)) ++h.counts[size_t(bin_of(v, lo, hi, bins))];
  return h;
}

long long Histogram::total() const {
  long long s = 0;
  for (long long c : counts) s += c;
  return s;
}

Histogram2D Histogram2D::of(const std::vector<double>& x, const std::vector<double>& y, int nx,
                            int ny, double xlo, double xhi, double ylo, double yhi) {
  if (x.size() != y.size()) throw InvalidArgument("histogram2d: x and y differ in length");
  if (nx < 1 || ny < 1) throw InvalidArgument("histogram2d: bins must be positive");
  Histogram2D h;
  h.xlo = xlo, h.xhi = xhi, h.ylo = ylo, h.yhi = yhi, h.nx = nx, h.ny = ny;
  h.counts.assign(size_t(nx) * ny, 0);
  for (size_t i = 0; i < x.size(); ++i)
    if (std::isfinite(x[i]) && std::isfinite(y[i]))
      ++h.counts[size_t(bin_of(y[i], ylo, yhi, ny)) * nx + bin_of(x[i], xlo, xhi, nx)];
  return h;
}

long long Histogram2D::total() const {
  long long s = 0;
  for (long long c : counts) s += c;
  return s;
}

std::string histogram_svg(const Histogram& h, const std::string& title, const std::string& xlabel) {
  const Frame f;
  std::ostringstream o;
  header(o, f, title);
  // Count axis up to a multiple of 4, so that its 5 ticks are whole numbers.
  const long long peak = std::max<long long>(1, *std::max_element(h.counts.begin(), h.counts.end()));
  const long long top = (peak + 3) / 4 * 4;
  const double bw = (f.x1() - f.x0()) / double(h.counts.size());
  for (size_t b = 0; b < h.counts.size(); ++b) {
    const double hh = (f.y0() - f.y1()) * double(h.counts[b]) / double(top);
    o << "<rect class=\"bar\" x=\"" << f.x0() + b * bw + 1 << "\" y=\"" << f.y0() - hh
      << "\" width=\"" << std::max(1.0, bw - 2) << "\" height=\"" << hh
      << "\" fill=\"#4a7bd0\"><title>" << h.counts[b] << "</title></rect>\n";
  }
  axes(o, f, h.lo, h.hi, 0, double(top), xlabel, "poses");
  o << "</svg>\n";
  return o.str();
}

std::string histogram2d_svg(const Histogram2D& h, const std::string& title,
                            const std::string& xlabel, const std::string& ylabel) {
  const Frame f;
  std::ostringstream o;
  header(o, f, title);
  const long long top = std::max<long long>(1, *std::max_element(h.counts.begin(), h.counts.end()));
  const double cw = (f.x1() - f.x0()) / h.nx, ch = (f.y0() - f.y1()) / h.ny;
  for (int iy = 0; iy < h.ny; ++iy)
    for (int ix = 0; ix < h.nx; ++ix) {
      const long long c = h.at(ix, iy);
      if (c == 0) continue;
      const double t = std::sqrt(double(c) / double(top));  // sqrt: small counts stay visible
      const int r = int(255 - 200 * t), g = int(255 - 150 * t), b = int(255 - 40 * t);
      o << "<rect class=\"cell\" x=\"" << f.x0() + ix * cw << "\" y=\"" << f.y0() - (iy + 1) * ch
        << "\" width=\"" << cw << "\" height=\"" << ch << "\" fill=\"rgb(" << r << ',' << g << ','
        << b << ")\"><title>" << c << "</title></rect>\n";
    }
  axes(o, f, h.xlo, h.xhi, h.ylo, h.yhi, xlabel, ylabel);
  o << "</svg>\n";
  return o.str();
}

std::string heatmap_svg(const std::vector<double>& values, int rows, int cols, const HeatmapOptions& op) {
  if (rows < 1 || cols < 1 || values.size() != size_t(rows) * size_t(cols) ||
      (!op.tooltips.empty() && op.tooltips.size() != values.size()))
    throw InvalidArgument("heatmap: " + std::to_string(values.size()) + " values and " +
                          std::to_string(op.tooltips.size()) + " tooltips for " + std::to_string(rows) + " x " +
                          std::to_string(cols) + " cells");
  if (!(op.hi > op.lo)) throw InvalidArgument("heatmap: the colour range needs hi > lo");
  auto rgb = [](const std::string& c) {
    std::array<int, 3> v{};
    if (c.size() != 7 || c[0] != '#' || c.find_first_not_of("0123456789abcdefABCDEF", 1) != std::string::npos)
      throw InvalidArgument("heatmap: colour \"" + c + "\" is not #rrggbb");
    for (int k = 0; k < 3; ++k) v[size_t(k)] = std::stoi(c.substr(size_t(1 + 2 * k), 2), nullptr, 16);
    return v;
  };
  const std::array<int, 3> a = rgb(op.low), z = rgb(op.high);
  auto colour = [&](double v) {
    double t = std::clamp((v - op.lo) / (op.hi - op.lo), 0.0, 1.0);
    if (op.sqrt_scale) t = std::sqrt(t);
    char buf[32];
    std::snprintf(buf, sizeof buf, "rgb(%d,%d,%d)", int(std::lround(a[0] + t * (z[0] - a[0]))),
                  int(std::lround(a[1] + t * (z[1] - a[1]))), int(std::lround(a[2] + t * (z[2] - a[2]))));
    return std::string(buf);
  };
  Frame f;
  f.W = 470, f.H = 440, f.L = 50, f.R = 70, f.T = 40, f.B = 50;
  const double side = std::min(f.x1() - f.x0(), f.y0() - f.y1());
  const double cw = side / cols, ch = side / rows, x0 = f.x0(), y0 = f.y1();
  std::ostringstream o;
  header(o, f, op.title);
  o << "<rect x=\"" << x0 << "\" y=\"" << y0 << "\" width=\"" << cw * cols << "\" height=\"" << ch * rows
    << "\" fill=\"none\" stroke=\"#bbb\"/>\n";
  for (int r = 0; r < rows; ++r)
    for (int c = 0; c < cols; ++c) {
      const size_t i = size_t(r) * size_t(cols) + size_t(c);
      const double v = values[i];
      if (std::isnan(v)) continue;
      o << "<rect class=\"cell\" x=\"" << x0 + c * cw << "\" y=\"" << y0 + r * ch << "\" width=\"" << cw
        << "\" height=\"" << ch << "\" fill=\"" << colour(v) << "\"><title>"
        << escape(op.tooltips.empty() ? num(v) : op.tooltips[i]) << "</title></rect>\n";
    }
  const int every = op.tick_every > 0 ? op.tick_every : std::max(1, (std::max(rows, cols) + 7) / 8);
  for (int c = 0; c < cols; c += every)
    o << "<text x=\"" << x0 + (c + 0.5) * cw << "\" y=\"" << y0 + rows * ch + 14
      << "\" text-anchor=\"middle\" font-size=\"10\">" << c << "</text>\n";
  for (int r = 0; r < rows; r += every)
    o << "<text x=\"" << x0 - 4 << "\" y=\"" << y0 + (r + 0.5) * ch + 3
      << "\" text-anchor=\"end\" font-size=\"10\">" << r << "</text>\n";
  o << "<text x=\"" << x0 + cols * cw / 2 << "\" y=\"" << y0 + rows * ch + 32 << "\" text-anchor=\"middle\">"
    << escape(op.xlabel) << "</text>\n"
    << "<text transform=\"translate(14 " << y0 + rows * ch / 2 << ") rotate(-90)\" text-anchor=\"middle\">"
    << escape(op.ylabel) << "</text>\n";
  // Colour bar: 20 steps from lo (bottom) to hi (top).
  const double bx = x0 + cols * cw + 16, bh = rows * ch;
  for (int k = 0; k < 20; ++k)
    o << "<rect x=\"" << bx << "\" y=\"" << y0 + bh * (19 - k) / 20.0 << "\" width=\"12\" height=\""
      << bh / 20.0 + 0.5 << "\" fill=\"" << colour(op.lo + (k + 0.5) / 20.0 * (op.hi - op.lo)) << "\"/>\n";
  auto bar_label = [&](double v) {
    if (!op.percent) return num(v);
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.3g%%", 100 * v);
    return std::string(buf);
  };
  o << "<text x=\"" << bx + 16 << "\" y=\"" << y0 + 10 << "\" font-size=\"10\">" << bar_label(op.hi) << "</text>\n"
    << "<text x=\"" << bx + 16 << "\" y=\"" << y0 + bh << "\" font-size=\"10\">" << bar_label(op.lo) << "</text>\n";
  o << "</svg>\n";
  return o.str();
}

namespace {

// "50k", "1M", "2.5M", "0.3", "120": short tick labels.
std::string compact(double v) {
  char buf[32];
  const double a = std::fabs(v);
  if (a >= 1e6) std::snprintf(buf, sizeof buf, "%gM", v / 1e6);
  else if (a >= 1e4) std::snprintf(buf, sizeof buf, "%gk", v / 1e3);
  else std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

// Multiples of a 1-2-5 step inside [lo, hi], about `want` of them.
std::vector<double> linear_ticks(double lo, double hi, int want) {
  std::vector<double> t;
  if (!(hi > lo)) return {lo};
  const double raw = (hi - lo) / want, mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * mag >= raw) {
      step = m * mag;
      break;
    }
  // Integer multiples (a float accumulator could stall where step is below the spacing of lo).
  const double k0 = std::ceil(lo / step - 1e-9), k1 = std::floor(hi / step + 1e-9);
  if (!(k1 - k0 < 100) || !(k1 >= k0) || std::fabs(k0) > 1e15) return {lo, hi};
  for (int i = 0; i <= int(k1 - k0); ++i) {
    const double k = k0 + i;
    t.push_back(k == 0 ? 0.0 : k * step);
  }
  return t;
}

// 1, 2, 5 x 10^k inside [lo, hi] (only the powers of ten when that gives more than 9).
std::vector<double> log_ticks(double lo, double hi) {
  std::vector<double> all, decades;
  for (int k = int(std::floor(std::log10(lo))); k <= int(std::ceil(std::log10(hi))); ++k)
    for (double m : {1.0, 2.0, 5.0}) {
      const double v = m * std::pow(10.0, k);
      if (v < lo * (1 - 1e-9) || v > hi * (1 + 1e-9)) continue;
      all.push_back(v);
      if (m == 1.0) decades.push_back(v);
    }
  if (all.size() > 9 && decades.size() >= 2) return decades;
  return all;
}

}  // namespace

std::string line_plot_svg(const std::vector<LineSeries>& series, const LinePlotOptions& opt) {
  double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
  for (const LineSeries& s : series) {
    if (s.x.size() != s.y.size())
      throw InvalidArgument("line plot: series \"" + s.name + "\" has " + std::to_string(s.x.size()) +
                            " x and " + std::to_string(s.y.size()) + " y values");
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      if (opt.log_x && !(s.x[i] > 0))
        throw InvalidArgument("line plot: series \"" + s.name + "\" has x = " + num(s.x[i]) + " on a log axis");
      xlo = std::min(xlo, s.x[i]), xhi = std::max(xhi, s.x[i]);
      ylo = std::min(ylo, s.y[i]), yhi = std::max(yhi, s.y[i]);
    }
  }
  const bool empty = !(xlo <= xhi);
  if (empty) xlo = opt.log_x ? 1 : 0, xhi = opt.log_x ? 10 : 1, ylo = 0, yhi = 1;
  for (const auto& [v, label] : opt.references)
    if (std::isfinite(v)) ylo = std::min(ylo, v), yhi = std::max(yhi, v);
  // x range: padded (in log units on a log axis) so that end points do not sit on the frame.
  if (opt.log_x) {
    const double a = std::log10(xlo), b = std::log10(xhi), pad = std::max(0.08, 0.05 * (b - a));
    xlo = std::pow(10.0, a - pad), xhi = std::pow(10.0, b + pad);
  } else {
    const double pad = xhi > xlo ? 0.05 * (xhi - xlo) : std::max(1.0, std::fabs(xlo) * 0.1);
    xlo -= pad, xhi += pad;
  }
  {
    const double pad = yhi > ylo ? 0.05 * (yhi - ylo) : std::max(opt.y_percent ? 0.01 : 1.0, std::fabs(ylo) * 0.1);
    ylo -= pad, yhi += pad;
  }
  if (std::isfinite(opt.ylo)) ylo = opt.ylo;
  if (std::isfinite(opt.yhi)) yhi = opt.yhi;
  if (!(yhi > ylo)) yhi = ylo + 1;

  // Legend rows below the plot (entries laid out left to right, wrapped).
  Frame f;
  f.W = 560;
  const double legend_x0 = f.L, legend_w = f.W - f.L - f.R, row_h = 18;
  std::vector<std::pair<double, int>> at;  // x offset, row of each entry
  {
    double x = 0;
    int row = 0;
    for (const LineSeries& s : series) {
      const double w = 40 + 7.2 * double(s.name.size());
      if (x > 0 && x + w > legend_w) x = 0, ++row;
      at.push_back({x, row});
      x += w;
    }
    const int rows = series.empty() ? 0 : at.back().second + 1;
    f.B = 55 + rows * row_h + (rows ? 8 : 0);
    f.H = 360 + rows * row_h + (rows ? 8 : 0);
  }
  const auto X = [&](double v) {
    const double t = opt.log_x ? (std::log10(v) - std::log10(xlo)) / (std::log10(xhi) - std::log10(xlo))
                               : (v - xlo) / (xhi - xlo);
    return f.x0() + t * (f.x1() - f.x0());
  };
  const auto Y = [&](double v) { return f.y0() - (v - ylo) / (yhi - ylo) * (f.y0() - f.y1()); };
  const auto ylabel_of = [&](double v, double step) {
    char buf[32];
    if (opt.y_percent) std::snprintf(buf, sizeof buf, step < 0.01 - 1e-12 ? "%.1f%%" : "%.0f%%", 100 * v);
    else return num(v);
    return std::string(buf);
  };

  std::ostringstream o;
  header(o, f, opt.title);
  // Grid and ticks.
  const std::vector<double> yt = linear_ticks(ylo, yhi, 5);
  const double ystep = yt.size() > 1 ? yt[1] - yt[0] : 1;
  for (double v : yt) {
    o << "<line x1=\"" << f.x0() << "\" y1=\"" << Y(v) << "\" x2=\"" << f.x1() << "\" y2=\"" << Y(v)
      << "\" stroke=\"#e4e4e4\"/>\n<text x=\"" << f.x0() - 6 << "\" y=\"" << Y(v) + 4
      << "\" text-anchor=\"end\">" << ylabel_of(v, ystep) << "</text>\n";
  }
  for (double v : opt.log_x ? log_ticks(xlo, xhi) : linear_ticks(xlo, xhi, 5)) {
    o << "<line x1=\"" << X(v) << "\" y1=\"" << f.y0() << "\" x2=\"" << X(v) << "\" y2=\"" << f.y0() + 4
      << "\" stroke=\"black\"/>\n<text x=\"" << X(v) << "\" y=\"" << f.y0() + 16
      << "\" text-anchor=\"middle\">" << compact(v) << "</text>\n";
  }
  o << "<line x1=\"" << f.x0() << "\" y1=\"" << f.y0() << "\" x2=\"" << f.x1() << "\" y2=\"" << f.y0()
    << "\" stroke=\"black\"/>\n<line x1=\"" << f.x0() << "\" y1=\"" << f.y0() << "\" x2=\"" << f.x0()
    << "\" y2=\"" << f.y1() << "\" stroke=\"black\"/>\n";
  o << "<text x=\"" << (f.x0() + f.x1()) / 2 << "\" y=\"" << f.y0() + 36 << "\" text-anchor=\"middle\">"
    << escape(opt.xlabel) << "</text>\n<text transform=\"translate(16 " << (f.y0() + f.y1()) / 2
    << ") rotate(-90)\" text-anchor=\"middle\">" << escape(opt.ylabel) << "</text>\n";
  // Reference lines.
  for (const auto& [v, label] : opt.references) {
    if (!std::isfinite(v) || v < ylo || v > yhi) continue;
    o << "<line class=\"ref\" x1=\"" << f.x0() << "\" y1=\"" << Y(v) << "\" x2=\"" << f.x1() << "\" y2=\""
      << Y(v) << "\" stroke=\"#b03030\" stroke-dasharray=\"2 3\"/>\n<text x=\"" << f.x1() - 4 << "\" y=\""
      << Y(v) - 4 << "\" text-anchor=\"end\" fill=\"#b03030\">" << escape(label) << "</text>\n";
  }
  // Series: polylines (broken at skipped points), then markers on top.
  for (const LineSeries& s : series) {
    std::vector<std::vector<std::pair<double, double>>> runs(1);
    for (size_t i = 0; i < s.x.size(); ++i) {
      const bool ok = std::isfinite(s.x[i]) && std::isfinite(s.y[i]);
      if (ok) runs.back().push_back({X(s.x[i]), Y(s.y[i])});
      else if (!runs.back().empty()) runs.emplace_back();
    }
    if (s.line)
      for (const auto& r : runs) {
        if (r.size() < 2) continue;
        o << "<polyline class=\"series\" fill=\"none\" stroke=\"" << escape(s.colour) << "\" stroke-width=\"2\""
          << (s.dashed ? " stroke-dasharray=\"6 4\"" : "") << " points=\"";
        for (size_t k = 0; k < r.size(); ++k) o << (k ? " " : "") << r[k].first << ',' << r[k].second;
        o << "\"/>\n";
      }
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      o << "<circle class=\"pt\" cx=\"" << X(s.x[i]) << "\" cy=\"" << Y(s.y[i]) << "\" r=\"3.5\" fill=\""
        << escape(s.colour) << "\"><title>" << escape(s.name) << ": " << compact(s.x[i]) << ", "
        << (opt.y_percent ? ylabel_of(s.y[i], 0.001) : num(s.y[i])) << "</title></circle>\n";
    }
  }
  // Legend.
  for (size_t k = 0; k < series.size(); ++k) {
    const LineSeries& s = series[k];
    const double x = legend_x0 + at[k].first, y = f.y0() + 52 + at[k].second * row_h;
    o << "<g class=\"legend\"><line x1=\"" << x << "\" y1=\"" << y - 4 << "\" x2=\"" << x + 22 << "\" y2=\""
      << y - 4 << "\" stroke=\"" << escape(s.colour) << "\" stroke-width=\"2\""
      << (s.dashed ? " stroke-dasharray=\"6 4\"" : "") << (s.line ? "" : " stroke-opacity=\"0\"")
      << "/><circle cx=\"" << x + 11 << "\" cy=\"" << y - 4 << "\" r=\"3.5\" fill=\"" << escape(s.colour)
      << "\"/><text x=\"" << x + 28 << "\" y=\"" << y << "\">" << escape(s.name) << "</text></g>\n";
  }
  if (empty)
    o << "<text x=\"" << (f.x0() + f.x1()) / 2 << "\" y=\"" << (f.y0() + f.y1()) / 2
      << "\" text-anchor=\"middle\" fill=\"#888\">no data</text>\n";
  o << "</svg>\n";
  return o.str();
}

void write_text_atomic(const std::string& path, const std::string& text) { write_file_atomic(path, text); }

std::array<float, 3> golden_hue(int k) {
  const float h = std::fmod(float(k) * 0.618034f, 1.0f) * 6.0f;
  const float x = 1.0f - std::fabs(std::fmod(h, 2.0f) - 1.0f);
  if (h < 1) return {1, x, 0};
  if (h < 2) return {x, 1, 0};
  if (h < 3) return {0, 1, x};
  if (h < 4) return {0, x, 1};
  if (h < 5) return {x, 0, 1};
  return {1, 0, x};
}

}  // namespace lcol
