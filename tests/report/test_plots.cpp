// Histogram binning against hand counts, and the SVG documents they draw.
#include <gtest/gtest.h>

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
