#include "nn/pose_space.h"

#include <algorithm>
#include <tbb/parallel_for.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "mesh/errors.h"
#include "mesh/input_file.h"
#include "mesh/json_file.h"
#include "mesh/io.h"

namespace lcol {

namespace fs = std::filesystem;

LatentBox LatentBox::from_codes(const MatrixXfR& Z, double factor) {
  if (Z.rows() == 0) throw InvalidArgument("LatentBox: no codes");
  LatentBox b;
  b.lo = Z.colwise().minCoeff().transpose();
  b.hi = Z.colwise().maxCoeff().transpose();
  for (Eigen::Index k = 0; k < b.lo.size(); ++k) {
    if (b.lo[k] <= 0 && b.hi[k] >= 0) {
      b.lo[k] *= float(factor);
      b.hi[k] *= float(factor);
    } else {
      const float mid = 0.5f * (b.lo[k] + b.hi[k]), half = 0.5f * (b.hi[k] - b.lo[k]);
      b.lo[k] = mid - float(factor) * half;
      b.hi[k] = mid + float(factor) * half;
    }
  }
  return b;
}

MatrixXfR LatentBox::sample(std::uint64_t seed, std::int64_t first, std::int64_t n) const {
  MatrixXfR Z(n, lo.size());
  for (std::int64_t r = 0; r < n; ++r) {
    // A generator per code, seeded from (seed, index): any shard reproduces any code.
    std::seed_seq seq{std::uint32_t(seed), std::uint32_t(seed >> 32), std::uint32_t(first + r),
                      std::uint32_t((first + r) >> 32)};
    std::mt19937_64 g(seq);
    for (Eigen::Index k = 0; k < lo.size(); ++k) {
      // 53 random bits -> [0, 1): identical on every platform (no std:: distribution).
      const double u = double(g() >> 11) * (1.0 / 9007199254740992.0);
      Z(r, k) = float(lo[k] + u * (double(hi[k]) - lo[k]));
    }
  }
  return Z;
}

double LatentBox::excess(const float* z) const {
  double e = 0;
  for (Eigen::Index k = 0; k < lo.size(); ++k) {
    const double w = double(hi[k]) - double(lo[k]);
    const double out = std::max({double(lo[k]) - z[k], double(z[k]) - double(hi[k]), 0.0});
    e = std::max(e, w > 0 ? out / w : out);
  }
  return e;
}

PoseSpace::PoseSpace(TriMesh reference, FeatureScaling scaling, BilevelEmbedding embedding,
                     LatentBox box)
    : reference_(std::move(reference)),
      scaling_(std::move(scaling)),
      embedding_(std::move(embedding)),
      box_(std::move(box)) {
  const int nv = int(reference_.V.rows());
  if (scaling_.num_vertices() != nv || embedding_.num_vertices() != nv)
    throw TopologyError("pose space: reference has " + std::to_string(nv) + " vertices, scaling " +
                        std::to_string(scaling_.num_vertices()) + ", embedding " +
                        std::to_string(embedding_.num_vertices()));
  if (box_.lo.size() != embedding_.latent_dim())
    throw TopologyError("pose space: latent box has " + std::to_string(box_.lo.size()) +
                        " dimensions, embedding " + std::to_string(embedding_.latent_dim()));
  deformation_ = std::make_shared<DeformationModel>(reference_.F, reference_.V);
  decoder_ = embedding_.affine_decoder();
}

void save_scaling(const std::string& path, const FeatureScaling& s) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary);
    if (!f) throw IoError(path, "cannot write");
    const std::uint64_t n = std::uint64_t(s.lo.size());
    f.write("LCOLSCAL", 8);
    f.write(reinterpret_cast<const char*>(&n), 8);
    f.write(reinterpret_cast<const char*>(s.lo.data()), std::streamsize(8 * n));
    f.write(reinterpret_cast<const char*>(s.hi.data()), std::streamsize(8 * n));
    if (!f) throw IoError(path, "write failed");
  }
  fs::rename(tmp, path);
}

FeatureScaling load_scaling(const std::string& path) {
  InputFile f(path, "a scaling file");
  char magic[8];
  std::uint64_t n = 0;
  if (f.read(magic, 8) != 8 || f.read(&n, 8) != 8 || std::memcmp(magic, "LCOLSCAL", 8) != 0)
    throw ParseError(path, 0, "not a scaling file");
  const std::uint64_t size = f.size();
  if (n % 9 != 0 || size != 16 + 16 * n)
    throw ParseError(path, 0, "expected " + std::to_string(16 + 16 * n) + " bytes for " +
                                  std::to_string(n) + " dimensions, file has " + std::to_string(size));
  FeatureScaling s;
  s.lo.resize(Eigen::Index(n));
  s.hi.resize(Eigen::Index(n));
  if (f.read(s.lo.data(), 8 * n) != 8 * n || f.read(s.hi.data(), 8 * n) != 8 * n)
    throw ParseError(path, 0, "truncated");
  return s;
}

namespace {
LatentBox box_from_json(const nlohmann::json& meta, const std::string& path) {
  LatentBox box;
  try {
    const auto lo = meta.at("box").at("lo").get<std::vector<float>>();
    const auto hi = meta.at("box").at("hi").get<std::vector<float>>();
    box.lo = Eigen::Map<const Eigen::VectorXf>(lo.data(), Eigen::Index(lo.size()));
    box.hi = Eigen::Map<const Eigen::VectorXf>(hi.data(), Eigen::Index(hi.size()));
  } catch (const nlohmann::json::exception& e) {
    throw ParseError(path, 0, std::string("box: ") + e.what());
  }
  if (box.lo.size() != box.hi.size() || box.lo.size() == 0 || !(box.lo.array() <= box.hi.array()).all())
    throw ParseError(path, 0, "box: lo and hi must be non-empty, of one length, lo <= hi");
  return box;
}
}  // namespace

LatentBox LatentBox::load(const std::string& model_dir) {
  const std::string js = model_dir + "/model.json";
  return box_from_json(read_model_json(model_dir), js);
}

PoseSpace PoseSpace::load(const std::string& dir, ModelFingerprint& fingerprint) {
  return read_model_consistently(dir, fingerprint, [&] { return load(dir); });
}

PoseSpace PoseSpace::load(const std::string& dir) {
  const std::string js = dir + "/model.json";
  const nlohmann::json meta = read_model_json(dir);
  TriMesh ref = read_obj(dir + "/reference.obj");
  FeatureScaling scaling = load_scaling(dir + "/scaling.bin");
  BilevelEmbedding emb = BilevelEmbedding::load(dir + "/embedding.pt", int(ref.V.rows()));
  LatentBox box = box_from_json(meta, js);
  return PoseSpace(std::move(ref), std::move(scaling), std::move(emb), std::move(box));
}

void PoseSpace::save(const std::string& dir, const std::string& extra_json) const {
  fs::create_directories(dir);
  write_obj(dir + "/reference.obj", reference_.V, reference_.F);
  save_scaling(dir + "/scaling.bin", scaling_);
  embedding_.save(dir + "/embedding.pt");
  nlohmann::ordered_json meta = {
      {"format", "lcollision-model-1"},
      {"vertices", reference_.V.rows()},
      {"faces", reference_.F.rows()},
      {"z0", embedding_.z0()},
      {"z2", embedding_.z2()},
      {"latent_dim", embedding_.latent_dim()},
      {"box",
       {{"lo", std::vector<float>(box_.lo.data(), box_.lo.data() + box_.lo.size())},
        {"hi", std::vector<float>(box_.hi.data(), box_.hi.data() + box_.hi.size())}}}};
  const auto extra = nlohmann::json::parse(extra_json);
  for (auto it = extra.begin(); it != extra.end(); ++it) meta[it.key()] = it.value();
  const std::string path = dir + "/model.json", tmp = path + ".tmp";
  {
    std::ofstream o(tmp);
    o << meta.dump(1) << "\n";
    if (!o) throw IoError(path, "cannot write");
  }
  fs::rename(tmp, path);
}

Eigen::VectorXf PoseSpace::features(const Vertices& V) const {
  return scaling_.scale(acap_features_like(*deformation_, V, scaling_));
}

MatrixXfR PoseSpace::encode(const std::vector<Vertices>& meshes) const {
  MatrixXfR S(Eigen::Index(meshes.size()), 9 * reference_.V.rows());
  for (size_t i = 0; i < meshes.size(); ++i) S.row(Eigen::Index(i)) = features(meshes[i]).transpose();
  return embedding_.encode(S);
}

Vertices PoseSpace::mesh_from_features(const Eigen::Ref<const Eigen::VectorXf>& x) const {
  return mesh_from_features(x, reference_.V.colwise().mean().transpose());
}

Vertices PoseSpace::mesh_from_features(const Eigen::Ref<const Eigen::VectorXf>& x,
                                       const Vec3& centroid) const {
  return deformation_->reconstruct(gradients_from_acap(scaling_.unscale(x)), centroid);
}

std::vector<Vertices> PoseSpace::decode(const MatrixXfR& Z) const {
  if (Z.cols() != latent_dim())
    throw InvalidArgument("decode: codes have " + std::to_string(Z.cols()) +
                          " columns, expected " + std::to_string(latent_dim()));
  std::vector<Vertices> out(size_t(Z.rows()));
  tbb::parallel_for(Eigen::Index(0), Z.rows(), [&](Eigen::Index r) {
    out[size_t(r)] = decode_one(Z.row(r).data());
  });
  return out;
}

Vertices PoseSpace::decode_one(const float* z) const {
  Eigen::VectorXf x(decoder_.features());
  decoder_.decode(z, x.data());
  return mesh_from_features(x);
}

}  // namespace lcol
