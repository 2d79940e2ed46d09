// `augment` (label latent samples with the exact detector) and `decode` (samples to meshes).
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <dlfcn.h>
#include <sys/stat.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <filesystem>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>

#include "collision/clearance.h"
#include "collision/contacts.h"
#include "collision/region_distances.h"
#include "collision/self_collision.h"
#include "data/samples.h"
#include "data/samples_file.h"
#include "mesh/errors.h"
#include "mesh/io.h"
#include "mesh/json_file.h"
#include "nn/pose_space.h"

namespace lcol {

namespace fs = std::filesystem;

namespace {

// Codes decoded together in one pass over the decoder's matrix (AffineDecoder: each row's
// features are bit-identical to decoding it alone).
constexpr std::int64_t kDecodeRows = 8;

// The parallelism is over samples; BLAS threads inside each one-row product would only
// contend with it (OpenBLAS's idle threads spin). Found at run time, like the embedding does,
// so any libblas.so.3 works.
void one_blas_thread() {
  using Fn = void (*)(int);
  if (auto f = reinterpret_cast<Fn>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"))) f(1);
}

// Runs f(i) for i in [0, n) on the arena, rethrowing the first worker exception.
template <class F>
void parallel_rows(tbb::task_arena& arena, std::int64_t n, F&& f) {
  std::exception_ptr error;
  std::mutex m;
  arena.execute([&] {
    tbb::parallel_for(std::int64_t(0), n, [&](std::int64_t i) {
      try {
        f(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(m);
        if (!error) error = std::current_exception();
      }
    });
  });
  if (error) std::rethrow_exception(error);
}

// The evaluators of the optional labels (null when not asked for), built once per run.
struct OptionalLabellers {
  std::unique_ptr<ClearanceEvaluator> clearance;
  std::unique_ptr<ContactRegions> contacts;
};
OptionalLabellers optional_labellers(const PoseSpace& space, const ExtraLabels& extra) {
  OptionalLabellers l;
  if (extra.clearance_points > 0)
    l.clearance = std::make_unique<ClearanceEvaluator>(
        space.reference(), ClearanceOptions{extra.clearance_points, extra.clearance_exclusion});
  if (extra.contact_regions > 0)
    l.contacts = std::make_unique<ContactRegions>(space.reference(), space.faces(), extra.contact_regions);
  return l;
}

// Labels rows.zall (n codes) into rows: decoded kDecodeRows at a time, exact detector, pairs,
// colliding, energy, per-domain energies attention * vertex_energy (and the per-vertex
// energies of the first nve rows; the clearances when `clearance` is given, rows.clearance
// sized n; the contact types when `contacts` is given, rows.contacts sized n x row_bytes()).
// The one labelling routine of augment and label_codes.
void label_rows(const PoseSpace& space, const SelfCollisionDetector& detector,
                const Eigen::MatrixXd& attention, tbb::task_arena& arena, SampleRows& rows,
                std::int64_t nve, const std::function<void()>& on_sample,
                const ClearanceEvaluator* clearance, const ContactRegions* contacts) {
  const std::int64_t n = rows.zall.rows();
  parallel_rows(arena, (n + kDecodeRows - 1) / kDecodeRows, [&](std::int64_t mb) {
    const std::int64_t i0 = mb * kDecodeRows, m = std::min(kDecodeRows, n - i0);
    const MatrixXfR X = space.decoder().decode(rows.zall.middleRows(i0, m));
    for (std::int64_t i = i0; i < i0 + m; ++i) {
      const Vertices V = space.mesh_from_features(X.row(i - i0).transpose());
      const CollisionResult r = detector.detect(V);
      rows.energy[i] = r.energy;
      rows.pairs[i] = int(r.pairs.size());
      rows.colliding[size_t(i)] = r.colliding() ? 1 : 0;
      rows.domain_energy.row(i) = (attention * r.vertex_energy).cast<float>().transpose();
      if (i < nve) rows.vertex_energy.row(i) = r.vertex_energy.cast<float>().transpose();
      if (clearance) rows.clearance[i] = float(clearance->clearance(V));
      if (contacts) contacts->mark(r, rows.contacts.row(i).data());
      if (on_sample) on_sample();
    }
  });
}

void check_model_matches(const std::string& data, const SamplesInfo& in, const PoseSpace& space,
                         const ModelFingerprint& fingerprint, const std::string& model_dir) {
  if (!fingerprint.matches(in.model_fingerprint))
    throw InvalidArgument(data + ": written with another model (fingerprint " + in.model_fingerprint +
                          ", " + model_dir + " has " + fingerprint.current + ")");
  if (in.latent_dim != space.latent_dim() || in.z0 != space.embedding().z0() ||
      in.vertices != int(space.reference().rows()))
    throw InvalidArgument(data + ": latent_dim/z0/vertices do not match " + model_dir);
}

}  // namespace

AugmentSummary augment_samples(const std::string& model_dir, const std::string& out,
                               const AugmentOptions& o) {
  ModelFingerprint fingerprint;
  const PoseSpace space = PoseSpace::load(model_dir, fingerprint);
  SamplesInfo want = expected_info(o, space.latent_dim(), space.embedding().z0(),
                                   int(space.reference().rows()), fingerprint.current);
  std::error_code ec;
  SamplesFile file = [&] {
    if (!fs::exists(out, ec)) return SamplesFile::create(out, want);
    {
      // Compared read-only first: a refused rerun leaves the file's bytes as they were (an
      // HDF5 open for writing marks the superblock even when nothing is written).
      const SamplesFile f = SamplesFile::open(out, false);
      // A file begun before the fingerprint covered the reference resumes under its own.
      want.model_fingerprint = fingerprint.kept_by(f.info().model_fingerprint);
      const std::string diff = attribute_difference(f.info(), want, false);
      if (!diff.empty())
        throw InvalidArgument(out + ": exists from a run with other arguments (" + diff +
                              " here); rerun with the same arguments to resume, or remove it");
    }
    return SamplesFile::open(out, true);
  }();
  // A freshly created file is renamed into place at once: from here on it can be resumed.
  const bool created = !fs::exists(out, ec);
  if (created) {
    file.commit();
    file = SamplesFile::open(out, true);
  }
  // The file at `out` now is the one written: deleted or replaced meanwhile, the run must not
  // report its labels as saved (they went to an unlinked file).
  struct stat written {};
  const bool known = ::stat(out.c_str(), &written) == 0;
  auto check_still_there = [&] {
    struct stat now {};
    if (known && (::stat(out.c_str(), &now) != 0 || now.st_ino != written.st_ino || now.st_dev != written.st_dev))
      throw IoError(out, "was deleted or replaced while this run wrote it: the samples computed are not in "
                         "it; rerun augment");
  };
  AugmentSummary sum;
  sum.first = want.first;
  sum.rows = want.rows;
  const std::int64_t start = file.info().first_missing;
  sum.resumed_at = start < 0 ? want.rows : start;
  if (start < 0) {
    sum.complete = true;
    file.commit();
    return sum;
  }

  const SelfCollisionDetector detector(space.faces(), space.reference());
  const Eigen::MatrixXd attention = space.embedding().attention().cast<double>();  // z0 x #V
  const int L = want.latent_dim, K = want.z0, nv = want.vertices;
  const std::int64_t S = file.vertex_energy_rows();
  const OptionalLabellers extra =
      optional_labellers(space, ExtraLabels{want.clearance_points, want.clearance_exclusion, want.contact_regions});
  const ClearanceEvaluator* clearance = extra.clearance.get();
  const ContactRegions* contacts = extra.contacts.get();
  tbb::task_arena arena(o.threads > 0 ? o.threads : tbb::task_arena::automatic);
  one_blas_thread();
  const auto t0 = std::chrono::steady_clock::now();
  SampleRows rows;
  for (std::int64_t b = start; b < want.rows; b += o.block) {
    const std::int64_t n = std::min(o.block, want.rows - b);
    rows.resize(n, L, K);
    rows.zall = space.box().sample(want.seed, want.first + b, n);
    const std::int64_t nve = std::clamp<std::int64_t>(S - b, 0, n);
    rows.vertex_energy.resize(nve, nve > 0 ? nv : 0);
    rows.clearance.resize(clearance ? n : 0);
    rows.contacts.resize(contacts ? n : 0, contacts ? contacts->row_bytes() : 0);
    label_rows(space, detector, attention, arena, rows, nve, o.on_sample, clearance, contacts);
    file.write_rows(b, rows);
    file.flush();
    file.mark_done(b, b + n);
    file.flush();
    sum.computed += n;
    sum.colliding += std::count(rows.colliding.begin(), rows.colliding.end(), std::uint8_t(1));
    if (o.on_block && !o.on_block(b + n, want.rows) && b + n < want.rows) break;
  }
  sum.complete = sum.resumed_at + sum.computed == want.rows;
  file.commit();
  check_still_there();
  sum.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return sum;
}

LabelledSamples label_codes(const PoseSpace& space, const MatrixXfR& Z, int threads,
                            const std::function<void()>& on_sample, const ExtraLabels& extra) {
  const int L = space.latent_dim(), K = space.embedding().z0();
  if (Z.cols() != L)
    throw InvalidArgument("label_codes: codes have " + std::to_string(Z.cols()) +
                          " columns, the model's latent_dim is " + std::to_string(L));
  if (!Z.allFinite()) throw InvalidArgument("label_codes: codes contain NaN or infinite values");
  if (extra.contact_regions != 0) check_contact_regions(extra.contact_regions, int(space.reference().rows()), "label_codes");
  const SelfCollisionDetector detector(space.faces(), space.reference());
  const Eigen::MatrixXd attention = space.embedding().attention().cast<double>();  // z0 x #V
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  one_blas_thread();
  SampleRows rows;
  rows.resize(Z.rows(), L, K);
  rows.zall = Z;
  rows.vertex_energy.resize(0, 0);
  const OptionalLabellers labellers = optional_labellers(space, extra);
  const ClearanceEvaluator* clearance = labellers.clearance.get();
  const ContactRegions* contacts = labellers.contacts.get();
  rows.clearance.resize(clearance ? Z.rows() : 0);
  rows.contacts.resize(contacts ? Z.rows() : 0, contacts ? contacts->row_bytes() : 0);
  label_rows(space, detector, attention, arena, rows, 0, on_sample, clearance, contacts);
  LabelledSamples s;
  s.zall = std::move(rows.zall);
  s.domain_energy = std::move(rows.domain_energy);
  s.energy = std::move(rows.energy);
  s.pairs = std::move(rows.pairs);
  s.colliding = Eigen::Map<const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>>(
      rows.colliding.data(), Eigen::Index(rows.colliding.size()));
  s.clearance = std::move(rows.clearance);
  s.contact_regions = contacts ? extra.contact_regions : 0;
  s.contacts = std::move(rows.contacts);
  return s;
}

MatrixXfR region_distance_targets(const PoseSpace& space, const MatrixXfR& Z, int regions, int keys,
                                  int threads, const std::function<void()>& on_row) {
  const int L = space.latent_dim();
  if (Z.cols() != L)
    throw InvalidArgument("region distance targets: codes have " + std::to_string(Z.cols()) +
                          " columns, the model's latent_dim is " + std::to_string(L));
  if (!Z.allFinite()) throw InvalidArgument("region distance targets: codes contain NaN or infinite values");
  check_contact_regions(regions, int(space.reference().rows()), "region distance targets");
  const ContactRegions reg(space.reference(), space.faces(), regions);
  RegionDistanceOptions ro;
  ro.keys = keys;
  const RegionDistances rd(space.reference(), reg, ro);
  MatrixXfR out(Z.rows(), rd.types());
  tbb::task_arena arena(threads > 0 ? threads : tbb::task_arena::automatic);
  one_blas_thread();
  arena.execute([&] {
    tbb::parallel_for(tbb::blocked_range<Eigen::Index>(0, Z.rows(), 64), [&](const auto& r) {
      for (Eigen::Index i = r.begin(); i < r.end(); ++i) {
        rd.targets(space.decode_one(Z.row(i).data()), out.row(i).data());
        if (on_row) on_row();
      }
    });
  });
  return out;
}

PretrainingData pretraining_data(const PoseSpace& space, const PretrainingSet& p, int default_regions,
                                 int threads, const std::function<void()>& on_row) {
  if (p.codes < 0) throw InvalidArgument("pretraining: the number of codes must be >= 0, not " + std::to_string(p.codes));
  PretrainingData d;
  d.regions = p.regions > 0 ? p.regions : default_regions;
  d.codes = space.box().sample(p.seed, 0, p.codes);
  d.targets = region_distance_targets(space, d.codes, d.regions, p.keys, threads, on_row);
  return d;
}

void create_codes_file(const std::string& path, const std::string& model_fingerprint,
                       const PoseSpace& space, std::int64_t capacity, std::uint64_t seed,
                       const ExtraLabels& extra) {
  if (capacity <= 0) throw InvalidArgument(path + ": a codes file needs a positive capacity");
  SamplesInfo in;
  in.source = kCodesSource;
  in.seed = seed;
  in.first = 0;
  in.total = capacity;
  in.rows = capacity;
  in.latent_dim = space.latent_dim();
  in.z0 = space.embedding().z0();
  in.vertices = int(space.reference().rows());
  in.model_fingerprint = model_fingerprint;
  if (extra.clearance_points > 0) {
    check_clearance_options({extra.clearance_points, extra.clearance_exclusion}, path);
    in.clearance_points = extra.clearance_points;
    in.clearance_exclusion = extra.clearance_exclusion;
  }
  if (extra.contact_regions != 0) {
    check_contact_regions(extra.contact_regions, in.vertices, path);
    in.contact_regions = extra.contact_regions;
  }
  SamplesFile f = SamplesFile::create(path, in);
  f.commit();
}

void write_codes_rows(const std::string& path, std::int64_t begin, const LabelledSamples& s) {
  SamplesFile f = SamplesFile::open(path, true);
  const SamplesInfo& in = f.info();
  if (in.source != kCodesSource)
    throw InvalidArgument(path + ": not a codes file (source \"" + in.source +
                          "\"); augment files are written by augment only");
  const std::int64_t n = s.size();
  if (begin < 0 || begin + n > in.rows)
    throw InvalidArgument(path + ": rows [" + std::to_string(begin) + ", " +
                          std::to_string(begin + n) + ") outside its capacity " +
                          std::to_string(in.rows));
  if (s.zall.cols() != in.latent_dim || s.domain_energy.cols() != in.z0 || s.energy.size() != n ||
      s.pairs.size() != n || s.colliding.size() != n || s.domain_energy.rows() != n)
    throw InvalidArgument(path + ": samples do not match the file's latent_dim/z0");
  if (in.clearance_points > 0 && s.clearance.size() != n)
    throw InvalidArgument(path + ": the file stores clearances and the samples have " +
                          std::to_string(s.clearance.size()) + " for " + std::to_string(n) + " rows");
  if (in.contact_regions > 0 && n > 0 &&
      (s.contact_regions != in.contact_regions || s.contacts.rows() != n ||
       s.contacts.cols() != contact_row_bytes(in.contact_regions)))
    throw InvalidArgument(path + ": the file stores contact types of " + std::to_string(in.contact_regions) +
                          " regions and the samples have " +
                          (s.contact_regions > 0 ? std::to_string(s.contact_regions) + " regions, " : std::string("none, ")) +
                          std::to_string(s.contacts.rows()) + " rows of " + std::to_string(s.contacts.cols()) +
                          " bytes for " + std::to_string(n) + " rows");
  // Rows after the new ones are no longer valid (a resumed run rewrites from `begin` on).
  const std::vector<std::uint8_t> done = f.read_done();
  const auto last = std::find(done.rbegin(), done.rend(), std::uint8_t(1));
  const std::int64_t end_done = std::int64_t(done.rend() - last);
  if (end_done > begin + n) {
    f.clear_done(begin + n, end_done);
    f.flush();
  }
  SampleRows rows;
  rows.resize(n, in.latent_dim, in.z0);
  rows.zall = s.zall;
  rows.domain_energy = s.domain_energy;
  rows.energy = s.energy;
  rows.pairs = s.pairs;
  rows.colliding.assign(s.colliding.data(), s.colliding.data() + n);
  rows.vertex_energy.resize(0, 0);
  if (in.clearance_points > 0) rows.clearance = s.clearance;
  if (in.contact_regions > 0) rows.contacts = s.contacts;
  f.write_rows(begin, rows);
  f.flush();
  f.mark_done(begin, begin + n);
  f.flush();
  f.commit();
}

void write_codes_file(const std::string& path, const std::string& model_fingerprint,
                      const PoseSpace& space, const LabelledSamples& s, std::uint64_t seed) {
  const std::string tmp = path + ".part";
  std::error_code ec;
  fs::remove(tmp, ec);
  create_codes_file(tmp, model_fingerprint, space, std::max<std::int64_t>(1, s.size()), seed);
  if (s.size() > 0) write_codes_rows(tmp, 0, s);
  fs::rename(tmp, path, ec);
  if (ec) throw IoError(path, "cannot rename " + tmp + ": " + ec.message());
}

void decode_samples(const std::string& model_dir, const std::string& data, std::int64_t a,
                    std::int64_t b, const std::string& out_dir) {
  const SamplesFile file = SamplesFile::open(data, false);
  const SamplesInfo& in = file.info();
  if (a < in.first || b > in.first + in.rows || a >= b)
    throw InvalidArgument("--indices " + std::to_string(a) + ":" + std::to_string(b) + ": " + data +
                          " holds samples " + std::to_string(in.first) + ":" +
                          std::to_string(in.first + in.rows) + " (A:B with A < B)");
  const std::vector<std::uint8_t> done = file.read_done();
  for (std::int64_t i = a; i < b; ++i)
    if (!done[size_t(i - in.first)])
      throw InvalidArgument(data + ": sample " + std::to_string(i) + " is not done yet");
  ModelFingerprint fingerprint;
  const PoseSpace space = PoseSpace::load(model_dir, fingerprint);
  check_model_matches(data, in, space, fingerprint, model_dir);
  SampleRows rows;
  file.read_rows(a - in.first, b - a, rows, false);
  std::error_code ec;
  fs::create_directories(out_dir, ec);
  if (!fs::is_directory(out_dir, ec)) throw IoError(out_dir, "cannot create folder");
  // An earlier decode into this folder: its meshes (the indices its labels.json lists) go, so
  // that the folder never holds meshes its labels.json does not list. Nothing else is touched.
  if (const fs::path old = fs::path(out_dir) / "labels.json"; fs::is_regular_file(old, ec)) {
    try {
      const nlohmann::json js = read_json_file(old.string());
      if (js.is_object())
        for (auto it = js.begin(); it != js.end(); ++it)
          if (!it.key().empty() && it.key().find_first_not_of("0123456789") == std::string::npos)
            fs::remove(fs::path(out_dir) / (it.key() + ".obj"), ec);
    } catch (const std::exception&) {
    }
  }
  tbb::task_arena arena;
  one_blas_thread();
  parallel_rows(arena, b - a, [&](std::int64_t i) {
    const Vertices V = space.decode_one(rows.zall.row(i).data());  // as augment decoded it
    write_obj((fs::path(out_dir) / (std::to_string(a + i) + ".obj")).string(), V, space.faces());
  });
  nlohmann::ordered_json labels = nlohmann::ordered_json::object();
  for (std::int64_t i = 0; i < b - a; ++i)
    labels[std::to_string(a + i)] = {{"colliding", rows.colliding[size_t(i)] != 0},
                                     {"pairs", rows.pairs[i]},
                                     {"energy", rows.energy[i]}};
  const std::string path = (fs::path(out_dir) / "labels.json").string(), tmp = path + ".tmp";
  {
    std::ofstream f(tmp);
    f << labels.dump(1) << "\n";
    if (!f) throw IoError(path, "cannot write");
  }
  fs::rename(tmp, path, ec);
  if (ec) throw IoError(path, "cannot rename " + tmp + ": " + ec.message());
}

}  // namespace lcol
