// Stage 1 on a small synthetic family: determinism, resumable training, save/load, masks,
// latent box, and that level 2 improves on level 1.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <iterator>

#include "mesh/errors.h"
#include "nn/embedding_eval.h"
#include "nn/pose_space.h"
#include "../common/small_embedding.h"
#include "../common/temp_dir.h"
#include "../common/tube_family.h"

using namespace lcol;
namespace fs = std::filesystem;

namespace {

using lcol::test::Family;
using lcol::test::tube_family;

struct Prepared {
  Family fam;
  FeatureScaling scaling;
  MatrixXfR X;
};

Prepared prepare(int n) {
  Prepared p;
  p.fam = tube_family(n);
  const DeformationModel model(p.fam.rest.F, p.fam.poses[0]);
  const auto feats = acap_features(model, p.fam.poses);
  p.scaling = FeatureScaling::fit(feats);
  p.X.resize(n, 9 * p.fam.rest.V.rows());
  for (int i = 0; i < n; ++i) p.X.row(i) = p.scaling.scale(feats[size_t(i)]).transpose();
  return p;
}

EmbeddingOptions small_options() { return test::small_embedding_options(); }

std::string temp(const std::string& name) { return test::fresh_temp_dir("nn_" + name); }

}  // namespace

TEST(Embedding, SameSeedSameModelOtherSeedOtherModel) {
  const Prepared p = prepare(12);
  const EmbeddingOptions o = small_options();
  const BilevelEmbedding a = BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], o, "");
  const BilevelEmbedding b = BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], o, "");
  EXPECT_EQ(a.encode(p.X), b.encode(p.X));
  EmbeddingOptions o2 = o;
  o2.seed = 7;
  const BilevelEmbedding c = BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], o2, "");
  EXPECT_NE(a.encode(p.X), c.encode(p.X));
  EXPECT_EQ(a.latent_dim(), 3 + 3 * 2);
  EXPECT_EQ(a.encode(p.X).cols(), 9);
}

TEST(Embedding, AttentionIsASoftAssignment) {
  const Prepared p = prepare(10);
  const BilevelEmbedding a =
      BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], small_options(), "");
  const MatrixXfR M = a.attention();
  ASSERT_EQ(M.rows(), 3);
  ASSERT_EQ(M.cols(), p.fam.rest.V.rows());
  EXPECT_GE(M.minCoeff(), 0.0f);
  for (Eigen::Index i = 0; i < M.cols(); ++i) EXPECT_NEAR(M.col(i).sum(), 1.0f, 1e-5f);
}

TEST(Embedding, InterruptedTrainingResumesToTheSameModel) {
  const Prepared p = prepare(12);
  const EmbeddingOptions o = small_options();
  const BilevelEmbedding full = BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], o, "");
  const std::string ck = temp("resume") + "/checkpoint.pt";
  // Interrupt in level 1 after epoch 25 (the checkpoint holds epoch 20), then in level 2.
  for (int stop_level : {1, 2}) {
    try {
      BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], o, ck,
                              [&](const TrainProgress& t) {
                                if (t.level == stop_level && t.epoch == 25) throw std::runtime_error("interrupted");
                              });
      FAIL() << "not interrupted";
    } catch (const std::runtime_error&) {
    }
    ASSERT_TRUE(fs::exists(ck));
  }
  // The checkpoint (in level 2) is refused for other real-valued options, other features of
  // the same shape and another reference, not silently resumed (session-23 audit).
  for (int k = 0; k < 4; ++k) {
    EmbeddingOptions other = o;
    MatrixXfR X = p.X;
    Vertices ref = p.fam.poses[0];
    if (k == 0) other.lr *= 2;
    if (k == 1) other.sparsity += 1;
    if (k == 2) X.row(3).swap(X.row(4));
    if (k == 3) ref = p.fam.poses[1];
    EXPECT_THROW(BilevelEmbedding::train(X, p.fam.rest.F, ref, other, ck), Error) << k;
  }
  // Resumed in level 2, the run also reports level 1's last loss (it printed 0).
  double level1_loss = -1, full_level1_loss = -2;
  BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], o, "", [&](const TrainProgress& t) {
    if (t.level == 1) full_level1_loss = t.loss;
  });
  const BilevelEmbedding resumed =
      BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], o, ck, [&](const TrainProgress& t) {
        if (t.level == 1) level1_loss = t.loss;
      });
  EXPECT_EQ(resumed.encode(p.X), full.encode(p.X));
  EXPECT_EQ(level1_loss, full_level1_loss);
  // A checkpoint of other options is refused, not silently reused.
  EmbeddingOptions other = o;
  other.z2 = 3;
  EXPECT_THROW(BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], other, ck), Error);
  // More domains than vertices is refused before any training.
  other = o;
  other.z0 = int(p.fam.rest.V.rows()) + 1;
  EXPECT_THROW(BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], other, ""), InvalidArgument);
}

TEST(Embedding, SaveLoadRoundTripAndTopologyCheck) {
  const Prepared p = prepare(8);
  const BilevelEmbedding a =
      BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], small_options(), "");
  const std::string dir = temp("save");
  a.save(dir + "/e.pt");
  const BilevelEmbedding b = BilevelEmbedding::load(dir + "/e.pt", int(p.fam.rest.V.rows()));
  EXPECT_EQ(a.encode(p.X), b.encode(p.X));
  const MatrixXfR Z = a.encode(p.X);
  EXPECT_EQ(a.decode(Z), b.decode(Z));
  EXPECT_THROW(BilevelEmbedding::load(dir + "/e.pt", 5), TopologyError);
  {
    std::ofstream f(dir + "/junk.pt");
    f << "not a model";
  }
  EXPECT_THROW(BilevelEmbedding::load(dir + "/junk.pt"), Error);
  EXPECT_THROW(a.encode(MatrixXfR::Zero(2, 7)), InvalidArgument);
  EXPECT_THROW(a.decode(MatrixXfR::Zero(2, 4)), InvalidArgument);
}

TEST(Embedding, LevelTwoImprovesOnLevelOneAndPoseSpaceRoundTrips) {
  const Prepared p = prepare(16);
  EmbeddingOptions o = small_options();
  o.epochs1 = 150;
  o.epochs2 = 150;
  BilevelEmbedding emb = BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], o, "");
  const MatrixXfR Z = emb.encode(p.X);
  PoseSpace space(TriMesh{p.fam.poses[0], p.fam.rest.F}, p.scaling, std::move(emb),
                  LatentBox::from_codes(Z));
  const EmbeddingEvaluation ev = evaluate_embedding(space, p.X, p.fam.poses, {});
  EXPECT_LT(ev.train.bilevel, ev.train.level1);
  EXPECT_GT(ev.train.level1, 0.0);
  // Model folder round trip.
  const std::string dir = temp("space");
  space.save(dir);
  const PoseSpace back = PoseSpace::load(dir);
  EXPECT_EQ(back.latent_dim(), space.latent_dim());
  {
    // Loaded with its fingerprints: the folder's, as read alone.
    ModelFingerprint fp;
    const PoseSpace again = PoseSpace::load(dir, fp);
    EXPECT_EQ(fp.current, model_fingerprints(dir).current);
    EXPECT_EQ(fp.legacy, model_fingerprints(dir).legacy);
    EXPECT_EQ(again.decode_one(space.box().sample(3, 0, 1).data()), back.decode_one(space.box().sample(3, 0, 1).data()));
  }
  {
    // The folder rewritten during a read (deterministically, by the reader itself): the read
    // is done again, and the value returned is the one read between two equal fingerprints,
    // recorded with them. model.json changing alone counts too (it is no part of the hash).
    const std::string meta = model_meta_bytes(dir), fp_before = model_fingerprints(dir).current;
    const std::string ref = [&] {
      std::ifstream in(dir + "/reference.obj", std::ios::binary);
      return std::string(std::istreambuf_iterator<char>(in), {});
    }();
    ASSERT_FALSE(meta.empty());
    int calls = 0;
    ModelFingerprint fp;
    const int seen = read_model_consistently(dir, fp, [&] {
      ++calls;
      if (calls == 1) std::ofstream(dir + "/reference.obj", std::ios::app) << "# rewritten\n";
      if (calls == 2) std::ofstream(dir + "/model.json", std::ios::app) << "\n";
      return calls;
    });
    EXPECT_EQ(seen, 3);
    EXPECT_EQ(fp.current, model_fingerprints(dir).current);
    EXPECT_NE(fp.current, fp_before);  // the rewritten folder's
    // A folder that changes at every read: IoError naming it, after three tries.
    calls = 0;
    try {
      read_model_consistently(dir, fp, [&] {
        ++calls;
        std::ofstream(dir + "/model.json", std::ios::app) << " ";
        return 0;
      });
      ADD_FAILURE() << "no error";
    } catch (const IoError& e) {
      EXPECT_EQ(e.file(), dir);
      EXPECT_NE(std::string(e.what()).find("changed while it was read"), std::string::npos) << e.what();
    }
    EXPECT_EQ(calls, 3);
    std::ofstream(dir + "/model.json", std::ios::binary | std::ios::trunc) << meta;
    std::ofstream(dir + "/reference.obj", std::ios::binary | std::ios::trunc) << ref;
    EXPECT_EQ(model_fingerprints(dir).current, fp_before);
  }
  const MatrixXfR S = space.box().sample(3, 0, 5);
  const auto a = space.decode(S), b = back.decode(S);
  ASSERT_EQ(a.size(), 5u);
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(a[i].allFinite());
    EXPECT_EQ(a[i], b[i]);
  }
}

TEST(LatentBox, SamplesDependOnlyOnSeedAndIndexAndStayInTheBox) {
  MatrixXfR Z(3, 2);
  Z << -1, 2, 0.5, 3, 1, 4;  // second coordinate does not contain 0: widened about its middle
  const LatentBox box = LatentBox::from_codes(Z);
  EXPECT_FLOAT_EQ(box.lo[0], -1.2f);
  EXPECT_FLOAT_EQ(box.hi[0], 1.2f);
  EXPECT_FLOAT_EQ(box.lo[1], 3 - 1.2f);
  EXPECT_FLOAT_EQ(box.hi[1], 3 + 1.2f);
  const MatrixXfR all = box.sample(42, 0, 100);
  const MatrixXfR tail = box.sample(42, 60, 40);
  EXPECT_EQ(MatrixXfR(all.bottomRows(40)), tail);
  EXPECT_NE(box.sample(43, 0, 100), all);
  for (Eigen::Index r = 0; r < all.rows(); ++r)
    for (int k = 0; k < 2; ++k) {
      EXPECT_GE(all(r, k), box.lo[k]);
      EXPECT_LE(all(r, k), box.hi[k]);
    }
}

TEST(PoseSpace, DamagedModelFoldersAreClearErrors) {
  const std::string dir = temp("damaged");
  EXPECT_THROW(PoseSpace::load(dir), IoError);
  {
    std::ofstream f(dir + "/model.json");
    f << "{ not json";
  }
  EXPECT_THROW(PoseSpace::load(dir), ParseError);
}

TEST(PoseSpace, PartsOfAnotherTopologyAreRefused) {
  const Prepared p = prepare(8);
  BilevelEmbedding emb =
      BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], small_options(), "");
  const MatrixXfR Z = emb.encode(p.X);
  // A reference mesh with fewer vertices than the embedding and scaling were made for.
  TriMesh other;
  other.V = p.fam.poses[0].topRows(10);
  other.F = Faces(1, 3);
  other.F << 0, 1, 2;
  EXPECT_THROW(PoseSpace(other, p.scaling, std::move(emb), LatentBox::from_codes(Z)), TopologyError);
  // A checkpoint written for other data (here: other poses) is refused.
  const std::string ck = temp("other_topology") + "/checkpoint.pt";
  BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], small_options(), ck);
  const Prepared q = prepare(9);
  EXPECT_THROW(BilevelEmbedding::train(q.X, q.fam.rest.F, q.fam.poses[0], small_options(), ck), Error);
}

// The decoder is affine: its extracted (A, c) reproduces the libtorch decoder on random codes
// (float rounding only), and a row decodes bit-identically alone or inside any batch.
TEST(AffineDecoder, MatchesTheNetworkAndIsIndependentOfTheBatch) {
  const Prepared p = prepare(10);
  EmbeddingOptions o = small_options();
  o.epochs1 = 20;
  o.epochs2 = 20;
  const BilevelEmbedding emb = BilevelEmbedding::train(p.X, p.fam.rest.F, p.fam.poses[0], o, "");
  const AffineDecoder dec = emb.affine_decoder();
  ASSERT_EQ(dec.latent_dim(), emb.latent_dim());
  ASSERT_EQ(dec.features(), 9 * emb.num_vertices());
  const LatentBox box = LatentBox::from_codes(emb.encode(p.X));
  const MatrixXfR Z = box.sample(7, 0, 37);
  const MatrixXfR net = emb.decode(Z), aff = dec.decode(Z);
  const double scale = net.cwiseAbs().maxCoeff();
  ASSERT_GT(scale, 0.0);
  EXPECT_LT((net - aff).cwiseAbs().maxCoeff(), 1e-5 * scale + 1e-6);
  // Not trivially affine: a nonzero linear part.
  EXPECT_GT(dec.A().cwiseAbs().maxCoeff(), 1e-4);
  for (int r : {0, 5, 36}) {
    Eigen::RowVectorXf x(dec.features());
    dec.decode(Z.row(r).data(), x.data());
    EXPECT_EQ(x, aff.row(r)) << r;
    const MatrixXfR alone = dec.decode(MatrixXfR(Z.row(r)));
    EXPECT_EQ(alone.row(0), aff.row(r)) << r;
  }
  EXPECT_THROW(dec.decode(MatrixXfR::Zero(2, emb.latent_dim() + 1)), InvalidArgument);
}
