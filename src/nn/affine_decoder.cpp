// AffineDecoder: X = Z A + c without libtorch, with a fixed summation order per entry.
#include <algorithm>

#include "mesh/errors.h"
#include "nn/embedding.h"

namespace lcol {

AffineDecoder::AffineDecoder(MatrixXfR A, Eigen::RowVectorXf c) : A_(std::move(A)), c_(std::move(c)) {
  if (A_.cols() != c_.size())
    throw InvalidArgument("affine decoder: A has " + std::to_string(A_.cols()) +
                          " columns, c has " + std::to_string(c_.size()));
}

namespace {
// Entries [j0, j1) of x = c + z A, summed over l in order (vectorised across j).
inline void decode_columns(const MatrixXfR& A, const Eigen::RowVectorXf& c, const float* z,
                           float* x, Eigen::Index j0, Eigen::Index j1) {
  const Eigen::Index L = A.rows(), n = A.cols();
  const float* cp = c.data();
  for (Eigen::Index j = j0; j < j1; ++j) x[j] = cp[j];
  for (Eigen::Index l = 0; l < L; ++l) {
    const float zl = z[l];
    const float* a = A.data() + l * n;
    for (Eigen::Index j = j0; j < j1; ++j) x[j] += zl * a[j];
  }
}
constexpr Eigen::Index kColumnBlock = 2048;  // L x 2048 floats of A stay in L2 for a block of rows
}  // namespace

void AffineDecoder::decode(const float* z, float* x) const {
  decode_columns(A_, c_, z, x, 0, A_.cols());
}

MatrixXfR AffineDecoder::decode(const MatrixXfR& Z) const {
  if (Z.cols() != A_.rows())
    throw InvalidArgument("affine decoder: codes have " + std::to_string(Z.cols()) +
                          " columns, expected " + std::to_string(A_.rows()));
  MatrixXfR X(Z.rows(), A_.cols());
  for (Eigen::Index j0 = 0; j0 < A_.cols(); j0 += kColumnBlock) {
    const Eigen::Index j1 = std::min<Eigen::Index>(A_.cols(), j0 + kColumnBlock);
    for (Eigen::Index r = 0; r < Z.rows(); ++r)
      decode_columns(A_, c_, Z.row(r).data(), X.row(r).data(), j0, j1);
  }
  return X;
}

}  // namespace lcol
