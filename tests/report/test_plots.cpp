// Histogram binning against hand counts, and the SVG documents they draw.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "mesh/errors.h"
#include "report/plots.h"

using namespace lcol;

namespace {
int count(const std::string& s, const std::string& what) {
  int n = 0;
  for (size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}
}  // namespace

TEST(Plots, HistogramBinsAndClamps) {
  const Histogram h = Histogram::of({-5, 0, 0.1, 0.5, 0.99, 1.0, 7, NAN}, 4, 0, 1);
  ASSERT_EQ(h.counts.size(), 4u);
  // bins [0,.25) [.25,.5) [.5,.75) [.75,1]: -5 and 0 and 0.1 -> 0; 0.5 -> 2; 0.99, 1.0, 7 -> 3
  EXPECT_EQ(h.counts, (std::vector<long long>{3, 0, 1, 3}));
  EXPECT_EQ(h.total(), 7);  // NaN is dropped
  const std::string svg = histogram_svg(h, "energy change <after/before>", "relative change");
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_EQ(count(svg, "class=\"bar\""), 4);
  EXPECT_NE(svg.find("&lt;after/before&gt;"), std::string::npos);  // escaped title
  EXPECT_NE(svg.find("</svg>"), std::string::npos);
  EXPECT_THROW(Histogram::of({1}, 0, 0, 1), InvalidArgument);
}

TEST(Plots, JointHistogramCountsEveryPairOnce) {
  const std::vector<double> x = {1, 2, 2, 9, 10}, y = {0.1, 0.1, 0.9, 0.5, 0.5};
  const Histogram2D h = Histogram2D::of(x, y, 2, 2, 0, 10, 0, 1);
  EXPECT_EQ(h.total(), 5);
  EXPECT_EQ(h.at(0, 0), 2);  // (1, .1), (2, .1)
  EXPECT_EQ(h.at(0, 1), 1);  // (2, .9)
  EXPECT_EQ(h.at(1, 1), 2);  // (9, .5), (10, .5): .5 is the upper bin, 10 clamps into bin 1
  const std::string svg = histogram2d_svg(h, "iterations and time", "iterations", "ms");
  EXPECT_EQ(count(svg, "class=\"cell\""), 3);  // empty cells are not drawn
  EXPECT_THROW(Histogram2D::of({1, 2}, {1}, 2, 2, 0, 1, 0, 1), InvalidArgument);
}

namespace {
// The values of attribute `attr` of every element starting with `tag` whose class is `cls`.
std::vector<double> attribute_values(const std::string& svg, const std::string& tag, const std::string& cls,
                                     const std::string& attr) {
  std::vector<double> out;
  const std::string open = "<" + tag + " class=\"" + cls + "\"";
  for (size_t p = svg.find(open); p != std::string::npos; p = svg.find(open, p + 1)) {
    const size_t end = svg.find('>', p);
    const size_t a = svg.find(" " + attr + "=\"", p);
    if (a == std::string::npos || a > end) continue;
    out.push_back(std::stod(svg.substr(a + attr.size() + 3)));
  }
  return out;
}
}  // namespace

TEST(Plots, LineChartPlacesPointsOnItsAxes) {
  // Linear x: 0, 1, 3 -> horizontal gaps 1 : 2; y grows upwards (smaller SVG y).
  LineSeries a{"net <a>", "#123456", {0, 1, 3}, {0.80, 0.85, 0.95}, false, true};
  LinePlotOptions o;
  o.title = "accuracy";
  o.y_percent = true;
  o.references = {{0.97, "97%"}};
  std::string svg = line_plot_svg({a}, o);
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  std::vector<double> cx = attribute_values(svg, "circle", "pt", "cx"), cy = attribute_values(svg, "circle", "pt", "cy");
  ASSERT_EQ(cx.size(), 3u);
  EXPECT_NEAR((cx[2] - cx[1]) / (cx[1] - cx[0]), 2.0, 1e-3);
  EXPECT_GT(cy[0], cy[1]);
  EXPECT_NEAR((cy[1] - cy[2]) / (cy[0] - cy[1]), 2.0, 1e-3);  // 0.05 vs 0.10 apart
  EXPECT_EQ(count(svg, "class=\"series\""), 1);
  EXPECT_EQ(count(svg, "class=\"ref\""), 1);  // inside the (auto) range, which it widens
  const std::vector<double> ry = attribute_values(svg, "line", "ref", "y1");
  ASSERT_EQ(ry.size(), 1u);
  EXPECT_LT(ry[0], cy[2]);  // 97% is above 95%
  EXPECT_NE(svg.find("%</text>"), std::string::npos);  // percent ticks
  EXPECT_NE(svg.find("net &lt;a&gt;"), std::string::npos);
  EXPECT_EQ(count(svg, "class=\"legend\""), 1);

  // Log x: 1e3, 1e4, 1e5 equally spaced; a NaN point breaks the line and is not drawn;
  // markers-only series have no polyline; a fixed y range leaves out references outside it.
  LineSeries b{"b", "red", {1e3, 1e4, NAN, 1e5, 1e6}, {0.5, 0.6, 0.7, 0.8, 0.9}, true, true};
  LineSeries c{"c", "green", {2e3, 2e4}, {0.5, 0.55}, false, false};
  o.log_x = true;
  o.ylo = 0.4, o.yhi = 0.96;
  svg = line_plot_svg({b, c}, o);
  cx = attribute_values(svg, "circle", "pt", "cx");
  ASSERT_EQ(cx.size(), 6u);  // 4 finite of b, 2 of c
  EXPECT_NEAR(cx[1] - cx[0], cx[3] - cx[2], 1e-3);  // 1e3->1e4 and 1e5->1e6
  EXPECT_NEAR(cx[5] - cx[4], cx[1] - cx[0], 1e-3);  // c's decade
  EXPECT_EQ(count(svg, "class=\"series\""), 2);     // b: [1e3, 1e4] and [1e5, 1e6]; c: none
  EXPECT_EQ(count(svg, "stroke-dasharray=\"6 4\" points"), 2);
  EXPECT_EQ(count(svg, "class=\"ref\""), 0);  // 0.97 > yhi
  EXPECT_NE(svg.find(">10k</text>"), std::string::npos);
  EXPECT_NE(svg.find(">1M</text>"), std::string::npos);
  EXPECT_EQ(count(svg, "class=\"legend\""), 2);

  EXPECT_NE(line_plot_svg({}, LinePlotOptions{}).find("no data"), std::string::npos);
  // A range far below the spacing of its values still ends (ticks at the ends only).
  LinePlotOptions narrow;
  narrow.ylo = 1e6, narrow.yhi = std::nextafter(std::nextafter(1e6, 2e6), 2e6);  // 2 ulps apart
  EXPECT_NE(line_plot_svg({LineSeries{"flat", "red", {1, 2}, {1e6, 1e6}, false, true}}, narrow).find("</svg>"),
            std::string::npos);
  EXPECT_THROW(line_plot_svg({LineSeries{"bad", "red", {1, 2}, {1}, false, true}}, LinePlotOptions{}), InvalidArgument);
  LinePlotOptions lg;
  lg.log_x = true;
  EXPECT_THROW(line_plot_svg({LineSeries{"zero", "red", {0, 1}, {1, 2}, false, true}}, lg), InvalidArgument);
}

// A heat map draws one cell per finite value, at its row and column, coloured between the two
// end colours, with the given tooltips; NaN cells are blank, and bad shapes are refused.
TEST(Plots, HeatmapPlacesCellsByRowAndColumn) {
  const double nan = NAN;
  const std::vector<double> v = {0.0, 1.0, nan,  //
                                 0.5, 2.0, -1.0};
  HeatmapOptions o;
  o.title = "pairs <a, b>";
  o.low = "#000000";
  o.high = "#ff0000";
  const std::string svg = heatmap_svg(v, 2, 3, o);
  EXPECT_EQ(svg.rfind("<svg", 0), 0u);
  EXPECT_EQ(count(svg, "class=\"cell\""), 5);  // the NaN is not drawn
  const std::vector<double> x = attribute_values(svg, "rect", "cell", "x"),
                            y = attribute_values(svg, "rect", "cell", "y"),
                            w = attribute_values(svg, "rect", "cell", "width");
  ASSERT_EQ(x.size(), 5u);
  // Cells in row-major order: (0,0), (0,1), (1,0), (1,1), (1,2).
  EXPECT_NEAR(x[1] - x[0], w[0], 0.01);  // 6 significant digits in the SVG
  EXPECT_NEAR(x[2], x[0], 1e-9);
  EXPECT_NEAR(x[4] - x[2], 2 * w[0], 0.01);
  EXPECT_GT(y[2], y[0]);  // row 1 below row 0
  EXPECT_NEAR(y[3], y[2], 1e-9);
  // Colours: 0 -> low, 1 and 2 (clamped) -> high, 0.5 -> half way, -1 clamped to low.
  EXPECT_EQ(count(svg, "fill=\"rgb(0,0,0)\"><title>"), 2);
  EXPECT_EQ(count(svg, "fill=\"rgb(255,0,0)\"><title>"), 2);
  EXPECT_EQ(count(svg, "fill=\"rgb(128,0,0)\"><title>"), 1);
  EXPECT_NE(svg.find("pairs &lt;a, b&gt;"), std::string::npos);
  o.sqrt_scale = true;  // 0.5 -> sqrt(0.5) = 0.707 of the way
  EXPECT_EQ(count(heatmap_svg(v, 2, 3, o), "fill=\"rgb(180,0,0)\"><title>"), 1);
  o.tooltips = {"a", "b", "c", "d", "e & f", "g"};
  EXPECT_NE(heatmap_svg(v, 2, 3, o).find("<title>e &amp; f</title>"), std::string::npos);
  o.tooltips = {"a"};
  EXPECT_THROW(heatmap_svg(v, 2, 3, o), InvalidArgument);
  o.tooltips.clear();
  EXPECT_THROW(heatmap_svg(v, 3, 3, o), InvalidArgument);
  EXPECT_THROW(heatmap_svg({}, 0, 0, o), InvalidArgument);
  o.hi = o.lo;
  EXPECT_THROW(heatmap_svg(v, 2, 3, o), InvalidArgument);
  o.hi = 1;
  o.high = "red";
  EXPECT_THROW(heatmap_svg(v, 2, 3, o), InvalidArgument);
}

// The golden-angle palette: hue frac(0.618034 k) on the six sextants of the colour wheel.
TEST(Plots, GoldenHueKnownValues) {
  const std::array<float, 3> red = golden_hue(0);
  EXPECT_FLOAT_EQ(red[0], 1.f);
  EXPECT_FLOAT_EQ(red[1], 0.f);
  EXPECT_FLOAT_EQ(red[2], 0.f);
  const std::array<float, 3> c1 = golden_hue(1);  // h = 6 x 0.618034 = 3.708: sextant (0, x, 1)
  EXPECT_FLOAT_EQ(c1[0], 0.f);
  EXPECT_NEAR(c1[1], 1.f - std::fabs(std::fmod(6 * 0.618034f, 2.f) - 1.f), 1e-6);
  EXPECT_NEAR(c1[1], 0.2918f, 1e-3);
  EXPECT_FLOAT_EQ(c1[2], 1.f);
  for (int k = 0; k < 200; ++k) {  // saturated: one channel 1, one 0, all in [0, 1]
    const std::array<float, 3> c = golden_hue(k);
    EXPECT_FLOAT_EQ(std::max({c[0], c[1], c[2]}), 1.f) << k;
    EXPECT_FLOAT_EQ(std::min({c[0], c[1], c[2]}), 0.f) << k;
  }
}
