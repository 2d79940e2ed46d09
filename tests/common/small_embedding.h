// Training options of the tiny stage-1 models the tests build on tube families (seconds).
#pragma once
#include "nn/embedding.h"

namespace lcol::test {

inline EmbeddingOptions small_embedding_options() {
  EmbeddingOptions o;
  o.z0 = 3;
  o.z2 = 2;
  o.epochs1 = 60;
  o.epochs2 = 40;
  o.batch = 4;
  o.lr = 3e-3;
  o.checkpoint_every = 10;
  return o;
}

}  // namespace lcol::test
