#include "report/plots.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>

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

void write_text_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary);
    if (!out) throw IoError(path, "cannot write");
    out << text;
    if (!out) throw IoError(path, "write failed");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw IoError(path, "cannot rename " + tmp + ": " + ec.message());
}

}  // namespace lcol
