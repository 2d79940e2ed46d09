// keep_input_detail (response/keep_detail.h) on hand-built sheets, independent of any network:
// a free input keeps all its detail in one check, a colliding one releases only the vertices
// around the contact (the rest stay exactly the input moved by the displacement), the result
// is free by a brute-force check, and the fallback and the errors are as documented.
#include "response/keep_detail.h"

#include <gtest/gtest.h>

#include <cmath>

#include "exact_reference.h"
#include "mesh/errors.h"

namespace {

using namespace lcol;

// Two parallel n x n grids of unit spacing, the lower at z = 0 and the upper at z = gap.
void two_sheets(int n, double gap, Vertices& V, Faces& F) {
  V.resize(2 * n * n, 3);
  F.resize(2 * 2 * (n - 1) * (n - 1), 3);
  int f = 0;
  for (int s = 0; s < 2; ++s) {
    const int o = s * n * n;
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) V.row(o + i * n + j) << i, j, s * gap;
    for (int i = 0; i + 1 < n; ++i)
      for (int j = 0; j + 1 < n; ++j) {
        const int a = o + i * n + j, b = a + 1, c = a + n, d = c + 1;
        F.row(f++) << a, b, d;
        F.row(f++) << a, d, c;
      }
  }
}

TEST(KeepDetail, FreeInputKeepsAllItsDetailInOneCheck) {
  Vertices A;
  Faces F;
  two_sheets(6, 1.0, A, F);
  const auto exact = make_exact_detector(F, A);
  // The start is the answer lowered by 0.1 (the response's displacement is +0.1 in z); the
  // input is the start with a small ripple the decode "missed".
  Vertices B = A, input = A;
  B.col(2).array() -= 0.1;
  for (int v = 0; v < A.rows(); ++v) input(v, 2) = B(v, 2) + 0.05 * std::sin(1.7 * v);
  const DetailAnswer d = keep_input_detail(*exact, F, input, B, A);
  ASSERT_TRUE(d.found);
  EXPECT_EQ(d.detail, 1.0);
  EXPECT_EQ(d.exact_checks, 1);
  EXPECT_TRUE(d.mesh.isApprox(input + A - B, 1e-15));
  EXPECT_EQ(test::brute_force_pairs(d.mesh, F), 0);
}

TEST(KeepDetail, ACollidingBumpIsReleasedAroundTheContactOnly) {
  const int n = 15;
  Vertices A;
  Faces F;
  two_sheets(n, 1.0, A, F);
  const auto exact = make_exact_detector(F, A);
  const Vertices B = A;  // no displacement: the answer is the start
  // The input: the upper sheet with a narrow bump pushed 1.5 down at its centre, through the
  // lower sheet.
  Vertices input = A;
  const int centre = n * n + (n / 2) * n + n / 2;
  for (int v = n * n; v < 2 * n * n; ++v) {
    const double r2 = (A.row(v) - A.row(centre)).head<2>().squaredNorm();
    input(v, 2) -= 1.5 * std::exp(-r2 / 0.3);
  }
  ASSERT_TRUE(exact_check(*exact, input).colliding);
  const DetailAnswer d = keep_input_detail(*exact, F, input, B, A);
  ASSERT_TRUE(d.found);
  EXPECT_EQ(test::brute_force_pairs(d.mesh, F), 0);
  EXPECT_FALSE(d.check.colliding);
  EXPECT_GT(d.exact_checks, 1);
  EXPECT_GT(d.detail, 0.0);  // most of this input's detail is the bump that collides
  EXPECT_LT(d.detail, 1.0);
  // Every vertex lies on its segment from the answer to the input; those far from the bump
  // (2 + kDetailRamp grid steps or more: the bump's colliding faces reach 1 step) are the
  // input exactly; `detail` is the weights' mean weighted by |R|.
  double kept = 0, total = 0;
  int far = 0;
  for (int v = 0; v < A.rows(); ++v) {
    const double R = input(v, 2) - B(v, 2);
    const double w = R == 0 ? 1.0 : (d.mesh(v, 2) - A(v, 2)) / R;
    EXPECT_TRUE(d.mesh.row(v).head<2>() == A.row(v).head<2>()) << v;
    EXPECT_GE(w, 0.0);
    EXPECT_LE(w, 1.0);
    kept += w * std::abs(R), total += std::abs(R);
    const double grid = (A.row(v) - A.row(centre)).head<2>().lpNorm<Eigen::Infinity>();
    if (grid >= 2 + kDetailRamp) {
      EXPECT_EQ(d.mesh.row(v), input.row(v)) << v;
      ++far;
    }
  }
  EXPECT_GT(far, 100);  // the upper sheet's outer rings (and the lower sheet's)
  EXPECT_NEAR(kept / total, d.detail, 1e-12);
}

TEST(KeepDetail, NoFreeRoundFallsBackToTheAnswer) {
  Vertices A;
  Faces F;
  two_sheets(8, 1.0, A, F);
  const auto exact = make_exact_detector(F, A);
  Vertices input = A;
  for (int v = 64; v < 128; ++v) input(v, 2) = 1 - 0.4 * A(v, 0);  // the upper sheet tilted through the lower
  const DetailAnswer d = keep_input_detail(*exact, F, input, A, A, 0);  // no recheck allowed
  EXPECT_FALSE(d.found);
  EXPECT_EQ(d.detail, 0.0);
  EXPECT_EQ(d.exact_checks, 1);
  EXPECT_EQ(d.mesh, A);
  EXPECT_THROW(keep_input_detail(*exact, F, input.topRows(10), A, A), InvalidArgument);
  EXPECT_THROW(keep_input_detail(*exact, F, input, A, A, -1), InvalidArgument);
}

// place_in_input_frame: the decoded meshes moved by the centroid offset, a certified answer
// checked again where it lands. Sheets 1e-9 apart are free at the origin; moved 1e8 up (the
// spacing of doubles there is 1.5e-8) they round onto one plane and overlap, so that answer
// must stay where it was decoded.
TEST(KeepDetail, PlacingInTheInputFrameKeepsARoundedAnswerWhereItWasCertified) {
  Vertices A;
  Faces F;
  two_sheets(5, 1e-9, A, F);
  const auto exact = make_exact_detector(F, A);
  ASSERT_EQ(test::brute_force_pairs(A, F), 0);
  ResolveResult r;
  r.mesh_before = A;
  r.mesh_before.col(0).array() += 0.25;
  r.mesh_after = A;
  r.certified = true;

  const Eigen::RowVector3d small(3, -2, 0.5);
  PlacedResponse p = place_in_input_frame(*exact, r, small);
  EXPECT_TRUE(p.placed);
  EXPECT_EQ(p.exact_checks, 1);
  EXPECT_EQ(p.after, (r.mesh_after.rowwise() + small).eval());
  EXPECT_EQ(p.before, (r.mesh_before.rowwise() + small).eval());

  const Eigen::RowVector3d far(0, 0, 1e8);
  ASSERT_GT(test::brute_force_pairs((A.rowwise() + far).eval(), F), 0);
  p = place_in_input_frame(*exact, r, far);
  EXPECT_FALSE(p.placed);
  EXPECT_EQ(p.exact_checks, 1);
  EXPECT_EQ(p.after, r.mesh_after);
  EXPECT_EQ(p.before, r.mesh_before);

  // An answer that is not certified is placed without a check (there is nothing to keep).
  r.certified = false;
  p = place_in_input_frame(*exact, r, far);
  EXPECT_TRUE(p.placed);
  EXPECT_EQ(p.exact_checks, 0);
  EXPECT_EQ(p.after, (r.mesh_after.rowwise() + far).eval());
}

}  // namespace
