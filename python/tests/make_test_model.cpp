// lcol_py_test_model OUT_DIR [ACTIVATION]: the tiny world of the Python tests (seconds).
// A pinched tube family (tests/common/tube_family.h, many decoded box samples turn inside
// out), a small stage-1 embedding (tests/common/small_embedding.h) saved as OUT_DIR (a model
// folder PoseSpace::load reads), 800 box samples labelled by the exact detector, and a small
// detector (64-32-32 / 64-32-32-16 / 16-16, ACTIVATION = softplus by default: smooth, for the
// finite-difference tests) saved as OUT_DIR/detector.pt. Also writes OUT_DIR/starts.txt: up
// to 8 box codes (seed 12) the classifier calls colliding that truly collide, one per line.
#include <cstdio>
#include <exception>
#include <fstream>
#include <iomanip>
#include <string>

#include "collision/self_collision.h"
#include "common/tube_model.h"
#include "nn/detector.h"
#include "nn/fingerprint.h"
#include "nn/pose_space.h"
#include "response/exact.h"

using namespace lcol;

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: lcol_py_test_model OUT_DIR [relu|silu|softplus]\n");
    return 2;
  }
  try {
    const std::string out = argv[1];
    const PoseSpace space = test::tube_model().space;
    const auto exact = make_exact_detector(space.faces(), space.reference());

    const int M = 800;
    LabelledSamples s;
    s.zall = space.box().sample(11, 0, M);
    const std::vector<Vertices> meshes = space.decode(s.zall);
    const Eigen::MatrixXd A = space.embedding().attention().cast<double>();
    s.domain_energy.resize(M, A.rows());
    s.energy.resize(M);
    s.pairs.resize(M);
    s.colliding.resize(M);
    for (int i = 0; i < M; ++i) {
      const CollisionResult r = exact->detect(meshes[size_t(i)]);
      s.energy[i] = r.energy;
      s.pairs[i] = int(r.pairs.size());
      s.colliding[i] = r.colliding();
      s.domain_energy.row(i) = (A * r.vertex_energy).cast<float>().transpose();
    }
    DetectorNetOptions d;
    d.cse_hidden = {64, 32, 32};
    d.cp_hidden = {64, 32, 32, 16};
    d.classifier_hidden = {16, 16};
    d.epochs = 60;
    d.lr = 3e-3;
    d.activation = parse_activation(argc == 3 ? argv[2] : "softplus");
    CollisionDetectorNet net = CollisionDetectorNet::train(s, space.embedding().z0(), d);
    space.save(out);
    net.set_model_fingerprint(model_fingerprint(out));  // as train-detector records it
    net.save(out + "/detector.pt");

    const MatrixXfR cand = space.box().sample(12, 0, 200);
    const std::vector<Vertices> cm = space.decode(cand);
    std::ofstream starts(out + "/starts.txt");
    starts << std::setprecision(9);
    int kept = 0;
    for (int i = 0; i < cand.rows() && kept < 8; ++i)
      if (net.probability(cand.row(i).data()) > 0.5 && exact->collides(cm[size_t(i)])) {
        for (int j = 0; j < cand.cols(); ++j) starts << (j ? " " : "") << cand(i, j);
        starts << "\n";
        ++kept;
      }
    const DetectorEvaluation ev = evaluate(net, s, net.validation_indices());
    std::printf("test model: L = %d, %d/%d samples colliding, validation accuracy %.3f, %d starts\n",
                space.latent_dim(), int(s.colliding.cast<int>().sum()), M, ev.classify, kept);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "lcol_py_test_model: error: %s\n", e.what());
    return 1;
  }
}
