// Two triangles that cross (a known case) and the same two apart, through the installed
// headers and library: prints "pairs 1 0" when the exact detector agrees.
#include <cstdio>

#include "collision/self_collision.h"

int main() {
  lcol::Vertices V(6, 3);
  V << 0, 0, 0, 2, 0, 0, 0, 2, 0,  // z = 0
      0.5, 0.5, -1, 0.5, 0.5, 1, 1.5, 1.5, 0.5;  // pierces the first through (0.5, 0.5, 0)
  lcol::Faces F(2, 3);
  F << 0, 1, 2, 3, 4, 5;
  const lcol::SelfCollisionDetector det(F, V);
  const size_t crossing = det.detect(V).pairs.size();
  V.bottomRows(3).col(2).array() += 5;  // lifted clear of the first
  const size_t apart = det.detect(V).pairs.size();
  std::printf("pairs %zu %zu\n", crossing, apart);
  return crossing == 1 && apart == 0 ? 0 : 1;
}
