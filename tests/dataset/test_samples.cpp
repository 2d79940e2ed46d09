// Stage-2 training data on a tiny tube pose space trained in memory: labels against an
// independent recomputation, determinism (bytes), shards + merge, resumption, invariance to
// block size and threads, decode, typed errors, and the three commands through the CLI.
#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <atomic>
#include <hdf5.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <thread>

#include "../common/cli.h"
#include "../common/temp_dir.h"
#include "../common/tube_model.h"
#include "collision/clearance.h"
#include "collision/contacts.h"
#include "collision/region_distances.h"
#include "collision/self_collision.h"
#include "data/samples.h"
#include "data/samples_file.h"
#include "mesh/errors.h"
#include "mesh/io.h"
#include "nn/pose_space.h"

extern char** environ;

// Cli.KilledRunResumesToTheSameFile watches a child's file while it writes, which HDF5's file
// locks refuse; HDF5 reads the setting once, when the library starts, so it is set here.
static const bool kNoFileLocks = setenv("HDF5_USE_FILE_LOCKING", "FALSE", 1) == 0;

using namespace lcol;
namespace fs = std::filesystem;

namespace {

std::string temp(const std::string& name) { return test::fresh_temp_dir("dataset_" + name); }

std::string bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), {});
}

// A tube family pinched so far that some poses, and decoded samples of the 1.2x box, turn
// inside out and self-collide.
std::string make_model(std::uint64_t seed, const std::string& name) {
    const PoseSpace space = test::tube_model(seed).space;
    const std::string d = temp(name);
    space.save(d);
    return d;
}

const std::string& model_dir() {
  static const std::string dir = make_model(0, "model");
  return dir;
}

AugmentOptions options(std::int64_t M, std::uint64_t seed = 5) {
  AugmentOptions o;
  o.samples = M;
  o.seed = seed;
  o.block = 16;
  o.threads = 2;
  return o;
}

void expect_same_data(const LabelledSamples& a, const LabelledSamples& b) {
  EXPECT_EQ(a.zall, b.zall);
  EXPECT_EQ(a.domain_energy, b.domain_energy);
  EXPECT_EQ(a.energy, b.energy);
  EXPECT_EQ(a.pairs, b.pairs);
  EXPECT_EQ(a.colliding, b.colliding);
}

// The run of `o` as two shards dir/s1.h5, dir/s0.h5 (in that order).
std::vector<std::string> two_shards(const AugmentOptions& o, const std::string& dir) {
  std::vector<std::string> shards;
  for (int i : {1, 0}) {
    AugmentOptions sh = o;
    sh.shard_index = i;
    sh.shard_count = 2;
    shards.push_back(dir + "/s" + std::to_string(i) + ".h5");
    augment_samples(model_dir(), shards.back(), sh);
  }
  return shards;
}

}  // namespace

TEST(Augment, LabelsEqualAnIndependentRecomputation) {
  const std::string dir = temp("labels"), out = dir + "/s.h5";
  const std::int64_t M = 48;
  AugmentOptions o = options(M);
  const AugmentSummary sum = augment_samples(model_dir(), out, o);
  EXPECT_TRUE(sum.complete);
  EXPECT_EQ(sum.computed, M);
  const LabelledSamples s = read_samples(out);
  ASSERT_EQ(s.size(), M);
  const PoseSpace space = PoseSpace::load(model_dir());
  const MatrixXfR Z = space.box().sample(o.seed, 0, M);
  EXPECT_EQ(s.zall, Z);
  const Eigen::MatrixXd A = space.embedding().attention().cast<double>();
  int colliding = 0;
  for (std::int64_t i = 0; i < M; ++i) {
    const Vertices V = space.decode(Z.row(i))[0];
    const CollisionResult r = brute_force_self_collisions(V, space.faces());
    EXPECT_EQ(s.pairs[i], int(r.pairs.size())) << "sample " << i;
    EXPECT_EQ(s.colliding[i], r.colliding() ? 1 : 0) << "sample " << i;
    EXPECT_NEAR(s.energy[i], r.energy, 1e-12 * (1 + r.energy)) << "sample " << i;
    const Eigen::VectorXd de = A * r.vertex_energy;
    for (int k = 0; k < A.rows(); ++k)
      EXPECT_NEAR(s.domain_energy(i, k), de[k], 1e-6 * (1e-30 + r.energy)) << "sample " << i;
    EXPECT_NEAR(s.domain_energy.row(i).cast<double>().sum(), r.energy, 1e-5 * (1e-30 + r.energy));
    colliding += r.colliding();
  }
  EXPECT_EQ(sum.colliding, colliding);
  // The family is bent so that the test sees both kinds of samples.
  EXPECT_GT(colliding, 0);
  EXPECT_LT(colliding, M);
  const SamplesInfo in = read_samples_info(out);
  EXPECT_EQ(in.first, 0);
  EXPECT_EQ(in.total, M);
  EXPECT_EQ(in.latent_dim, space.latent_dim());
  EXPECT_EQ(in.z0, 3);
  EXPECT_EQ(in.vertices, int(space.reference().rows()));
  EXPECT_EQ(in.model_fingerprint, model_fingerprint(model_dir()));
  EXPECT_EQ(in.first_missing, -1);
}

TEST(Augment, SameSeedGivesIdenticalBytesOtherSeedOtherCodes) {
  const std::string dir = temp("seed");
  AugmentOptions o = options(40);
  o.vertex_energy = 10;
  augment_samples(model_dir(), dir + "/a.h5", o);
  augment_samples(model_dir(), dir + "/b.h5", o);
  EXPECT_EQ(bytes(dir + "/a.h5"), bytes(dir + "/b.h5"));
  EXPECT_FALSE(fs::exists(dir + "/a.h5.tmp"));
  o.seed = 6;
  augment_samples(model_dir(), dir + "/c.h5", o);
  EXPECT_NE(read_samples(dir + "/a.h5").zall, read_samples(dir + "/c.h5").zall);
}

TEST(Augment, BlockSizeAndThreadCountDoNotChangeTheFile) {
  const std::string dir = temp("blocks");
  AugmentOptions o = options(37);
  o.vertex_energy = 5;
  o.block = 256;
  o.threads = 2;
  augment_samples(model_dir(), dir + "/a.h5", o);
  o.block = 5;
  o.threads = 1;
  augment_samples(model_dir(), dir + "/b.h5", o);
  EXPECT_EQ(bytes(dir + "/a.h5"), bytes(dir + "/b.h5"));
}

TEST(Augment, ShardsMergedEqualOneRun) {
  const std::string dir = temp("shards");
  AugmentOptions o = options(41);
  o.vertex_energy = 20;  // spans shards 0 and 1
  augment_samples(model_dir(), dir + "/all.h5", o);
  std::vector<std::string> shards;
  for (int i : {2, 0, 1}) {  // any order
    AugmentOptions s = o;
    s.shard_index = i;
    s.shard_count = 3;
    const std::string p = dir + "/s" + std::to_string(i) + ".h5";
    const AugmentSummary sum = augment_samples(model_dir(), p, s);
    EXPECT_EQ(sum.first, i * 41 / 3);
    EXPECT_EQ(sum.rows, (i + 1) * 41 / 3 - i * 41 / 3);
    EXPECT_EQ(read_samples_info(p).first, i * 41 / 3);
    shards.push_back(p);
  }
  merge_samples(shards, dir + "/merged.h5");
  expect_same_data(read_samples(dir + "/merged.h5"), read_samples(dir + "/all.h5"));
  EXPECT_EQ(read_samples_info(dir + "/merged.h5").first, 0);
  EXPECT_EQ(bytes(dir + "/merged.h5"), bytes(dir + "/all.h5"));
}

TEST(Augment, InterruptedRunResumesToTheSameFile) {
  const std::string dir = temp("resume");
  AugmentOptions o = options(50);
  o.vertex_energy = 50;
  augment_samples(model_dir(), dir + "/full.h5", o);
  // Stopped after two blocks (as between blocks) ...
  AugmentOptions stop = o;
  int blocks = 0;
  stop.on_block = [&](std::int64_t, std::int64_t) { return ++blocks < 2; };
  const AugmentSummary a = augment_samples(model_dir(), dir + "/r.h5", stop);
  EXPECT_FALSE(a.complete);
  EXPECT_EQ(read_samples_info(dir + "/r.h5").done, 32);
  EXPECT_EQ(read_samples_info(dir + "/r.h5").first_missing, 32);
  EXPECT_THROW(read_samples(dir + "/r.h5"), ParseError);
  // ... then killed inside a block (a worker fails halfway through the third) ...
  AugmentOptions crash = o;
  std::atomic<int> n{0};
  crash.on_sample = [&] {
    if (++n == 8) throw std::runtime_error("killed");
  };
  EXPECT_THROW(augment_samples(model_dir(), dir + "/r.h5", crash), std::runtime_error);
  EXPECT_EQ(read_samples_info(dir + "/r.h5").done, 32);
  // ... and resumed with the same arguments.
  const AugmentSummary b = augment_samples(model_dir(), dir + "/r.h5", o);
  EXPECT_TRUE(b.complete);
  EXPECT_EQ(b.resumed_at, 32);
  EXPECT_EQ(b.computed, 18);
  EXPECT_EQ(bytes(dir + "/r.h5"), bytes(dir + "/full.h5"));
  // A finished file is left as it is.
  const AugmentSummary c = augment_samples(model_dir(), dir + "/r.h5", o);
  EXPECT_TRUE(c.complete);
  EXPECT_EQ(c.computed, 0);
}

// --clearance: each row's clearance is the evaluator's on the decoded mesh; label_codes gives
// the same; files without it read as empty; shards merge and runs resume to identical bytes;
// a resume with other clearance options is refused.
TEST(Augment, ClearanceLabelsMergeAndResume) {
  const std::string dir = temp("clearance");
  AugmentOptions o = options(40);
  o.clearance_points = 50;
  o.clearance_exclusion = 0.1;
  augment_samples(model_dir(), dir + "/c.h5", o);
  const LabelledSamples s = read_samples(dir + "/c.h5");
  const PoseSpace space = PoseSpace::load(model_dir());
  const ClearanceEvaluator ce(space.reference(), {50, 0.1});
  ASSERT_EQ(s.clearance.size(), 40);
  std::int64_t free_rows = 0;
  for (std::int64_t i = 0; i < 40; ++i) {
    const Vertices V = space.decode(s.zall.row(i))[0];
    EXPECT_EQ(s.clearance[i], float(ce.clearance(V))) << "sample " << i;
    EXPECT_GE(s.clearance[i], 0.f);
    free_rows += !s.colliding[i];
  }
  EXPECT_GT(free_rows, 0);
  const SamplesInfo in = read_samples_info(dir + "/c.h5");
  EXPECT_EQ(in.clearance_points, 50);
  EXPECT_EQ(in.clearance_exclusion, 0.1);
  const LabelledSamples l = label_codes(space, s.zall, 2, {}, ExtraLabels{50, 0.1});
  EXPECT_EQ(l.clearance, s.clearance);
  expect_same_data(l, s);
  EXPECT_EQ(label_codes(space, s.zall, 1).clearance.size(), 0);
  // Without --clearance: no dataset, and the other labels are the same.
  AugmentOptions plain = o;
  plain.clearance_points = 0;
  augment_samples(model_dir(), dir + "/p.h5", plain);
  const LabelledSamples p = read_samples(dir + "/p.h5");
  EXPECT_EQ(p.clearance.size(), 0);
  expect_same_data(p, s);
  EXPECT_EQ(read_samples_info(dir + "/p.h5").clearance_points, 0);
  // Shards merge to the single run's bytes.
  merge_samples(two_shards(o, dir), dir + "/m.h5");
  EXPECT_EQ(bytes(dir + "/m.h5"), bytes(dir + "/c.h5"));
  // Interrupted and resumed: the same bytes; other clearance options refuse to resume.
  AugmentOptions stop = o;
  stop.on_block = [](std::int64_t, std::int64_t) { return false; };
  augment_samples(model_dir(), dir + "/r.h5", stop);
  EXPECT_EQ(read_samples_info(dir + "/r.h5").done, 16);
  AugmentOptions other = o;
  other.clearance_exclusion = 0.2;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/r.h5", other), InvalidArgument);
  other = o;
  other.clearance_points = 0;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/r.h5", other), InvalidArgument);
  augment_samples(model_dir(), dir + "/r.h5", o);
  EXPECT_EQ(bytes(dir + "/r.h5"), bytes(dir + "/c.h5"));
  AugmentOptions bad = o;
  bad.clearance_points = 1;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/b.h5", bad), InvalidArgument);
  bad.clearance_points = 10;
  bad.clearance_exclusion = -1;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/b.h5", bad), InvalidArgument);
}

// --contacts R: each row's contact bits are ContactRegions::mark of the exact detector's pairs
// on the decoded mesh (recomputed here), all zero exactly when the sample is free; label_codes
// gives the same rows; shards merge and runs resume to identical bytes; a resume with another
// R (or none) is refused; files without it have neither /contacts nor contact_regions.
TEST(Augment, ContactLabelsMergeAndResume) {
  const std::string dir = temp("contacts");
  constexpr int R = 5;
  AugmentOptions o = options(40);
  o.contact_regions = R;
  augment_samples(model_dir(), dir + "/c.h5", o);
  const LabelledSamples s = read_samples(dir + "/c.h5");
  const PoseSpace space = PoseSpace::load(model_dir());
  const ContactRegions cr(space.reference(), space.faces(), R);
  ASSERT_EQ(s.contact_regions, R);
  ASSERT_EQ(s.contacts.rows(), 40);
  ASSERT_EQ(s.contacts.cols(), contact_row_bytes(R));
  ASSERT_EQ(contact_row_bytes(R), 2);  // 15 types: the last byte has unused bits
  std::vector<std::uint8_t> row(size_t(cr.row_bytes()));
  std::int64_t colliding = 0, several = 0;
  for (std::int64_t i = 0; i < 40; ++i) {
    const Vertices V = space.decode(s.zall.row(i))[0];
    const CollisionResult r = brute_force_self_collisions(V, space.faces());
    cr.mark(r, row.data());
    int types = 0;
    for (int b = 0; b < cr.row_bytes(); ++b) {
      EXPECT_EQ(s.contacts(i, b), row[size_t(b)]) << "sample " << i << " byte " << b;
      types += __builtin_popcount(s.contacts(i, b));
    }
    for (int t = cr.types(); t < 8 * cr.row_bytes(); ++t) EXPECT_FALSE(contact_bit(&s.contacts(i, 0), t));
    EXPECT_EQ(types > 0, s.colliding[i] != 0) << "sample " << i;
    colliding += s.colliding[i] != 0;
    several += types > 1;
  }
  EXPECT_GT(colliding, 0);
  EXPECT_LT(colliding, 40);
  std::printf("%lld of 40 samples collide, %lld with several contact types\n", (long long)colliding,
              (long long)several);
  EXPECT_EQ(read_samples_info(dir + "/c.h5").contact_regions, R);
  const LabelledSamples l = label_codes(space, s.zall, 2, {}, ExtraLabels{0, 0.12, R});
  EXPECT_EQ(l.contact_regions, R);
  EXPECT_EQ(l.contacts, s.contacts);
  expect_same_data(l, s);
  EXPECT_EQ(l.clearance.size(), 0);
  const LabelledSamples none = label_codes(space, s.zall, 1);
  EXPECT_EQ(none.contact_regions, 0);
  EXPECT_EQ(none.contacts.size(), 0);
  // Without --contacts: neither the dataset nor the attribute (not even their names), the
  // other labels the same.
  AugmentOptions plain = o;
  plain.contact_regions = 0;
  augment_samples(model_dir(), dir + "/p.h5", plain);
  const LabelledSamples p = read_samples(dir + "/p.h5");
  EXPECT_EQ(p.contact_regions, 0);
  EXPECT_EQ(p.contacts.size(), 0);
  expect_same_data(p, s);
  EXPECT_EQ(read_samples_info(dir + "/p.h5").contact_regions, 0);
  EXPECT_EQ(bytes(dir + "/p.h5").find("contact"), std::string::npos);
  EXPECT_NE(bytes(dir + "/c.h5").find("contact_regions"), std::string::npos);
  {
    const hid_t f = H5Fopen((dir + "/p.h5").c_str(), H5F_ACC_RDONLY, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    EXPECT_EQ(H5Lexists(f, "contacts", H5P_DEFAULT), 0);
    EXPECT_EQ(H5Aexists(f, "contact_regions"), 0);
    H5Fclose(f);
  }
  // Clearances and contact types together.
  AugmentOptions both = o;
  both.clearance_points = 50;
  both.clearance_exclusion = 0.1;
  augment_samples(model_dir(), dir + "/b.h5", both);
  const LabelledSamples bs = read_samples(dir + "/b.h5");
  EXPECT_EQ(bs.contacts, s.contacts);
  EXPECT_EQ(bs.clearance, label_codes(space, s.zall, 1, {}, ExtraLabels{50, 0.1}).clearance);
  // Shards merge to the single run's bytes; shards of another R do not merge.
  const std::vector<std::string> shards = two_shards(o, dir);
  merge_samples(shards, dir + "/m.h5");
  EXPECT_EQ(bytes(dir + "/m.h5"), bytes(dir + "/c.h5"));
  AugmentOptions sh4 = o;
  sh4.contact_regions = 4;
  sh4.shard_index = 1;
  sh4.shard_count = 2;
  augment_samples(model_dir(), dir + "/t1.h5", sh4);
  EXPECT_THROW(merge_samples({shards[1], dir + "/t1.h5"}, dir + "/m2.h5"), InvalidArgument);
  // Interrupted and resumed: the same bytes; another R, or none, refuses to resume.
  AugmentOptions stop = o;
  stop.on_block = [](std::int64_t, std::int64_t) { return false; };
  augment_samples(model_dir(), dir + "/r.h5", stop);
  EXPECT_EQ(read_samples_info(dir + "/r.h5").done, 16);
  for (int other_r : {4, 6, 0}) {
    AugmentOptions other = o;
    other.contact_regions = other_r;
    try {
      augment_samples(model_dir(), dir + "/r.h5", other);
      ADD_FAILURE() << "resumed with " << other_r << " regions";
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find("contact_regions"), std::string::npos) << e.what();
    }
  }
  augment_samples(model_dir(), dir + "/r.h5", o);
  EXPECT_EQ(bytes(dir + "/r.h5"), bytes(dir + "/c.h5"));
  // Bad R.
  AugmentOptions bad = o;
  bad.contact_regions = -1;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/x.h5", bad), InvalidArgument);
  bad.contact_regions = int(space.reference().rows()) + 1;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/x.h5", bad), InvalidArgument);
  EXPECT_FALSE(fs::exists(dir + "/x.h5"));
  EXPECT_THROW(label_codes(space, s.zall, 1, {}, ExtraLabels{0, 0.12, -2}), InvalidArgument);
}

// A contact_regions attribute <= 0, or a /contacts dataset of another shape than R gives, is a
// ParseError naming the file (read_samples and read_samples_info).
TEST(Augment, DamagedContactLayoutIsAParseError) {
  const std::string dir = temp("contacts_bad");
  AugmentOptions o = options(20);
  o.contact_regions = 5;  // 2 bytes per row
  augment_samples(model_dir(), dir + "/c.h5", o);
  const std::string good = bytes(dir + "/c.h5");
  auto set_regions = [&](const std::string& path, int value) {
    {
      std::ofstream f(path, std::ios::binary);
      f.write(good.data(), std::streamsize(good.size()));
    }
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    const hid_t a = H5Aopen(f, "contact_regions", H5P_DEFAULT);
    ASSERT_GE(a, 0);
    ASSERT_GE(H5Awrite(a, H5T_NATIVE_INT, &value), 0);
    H5Aclose(a);
    H5Fclose(f);
  };
  // 0 and -3: bad attribute; 6 (3 bytes per row) and 2 (1 byte): the dataset's shape is wrong.
  for (int value : {0, -3, 6, 2}) {
    const std::string path = dir + "/bad" + std::to_string(value) + ".h5";
    set_regions(path, value);
    for (int k = 0; k < 2; ++k) {
      try {
        if (k == 0) read_samples(path);
        else read_samples_info(path);
        ADD_FAILURE() << "contact_regions " << value << " was accepted";
      } catch (const ParseError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find(path), std::string::npos) << what;
        EXPECT_NE(what.find(value > 0 ? "/contacts" : "contact_regions"), std::string::npos) << what;
      }
    }
  }
  // A file that claims contacts without the dataset.
  const std::string path = dir + "/nodata.h5";
  {
    AugmentOptions plain = o;
    plain.contact_regions = 0;
    augment_samples(model_dir(), path, plain);
    const hid_t f = H5Fopen(path.c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    const hid_t sp = H5Screate(H5S_SCALAR);
    const hid_t a = H5Acreate2(f, "contact_regions", H5T_STD_I32LE, sp, H5P_DEFAULT, H5P_DEFAULT);
    const int five = 5;
    ASSERT_GE(H5Awrite(a, H5T_NATIVE_INT, &five), 0);
    H5Aclose(a);
    H5Sclose(sp);
    H5Fclose(f);
  }
  EXPECT_THROW(read_samples(path), ParseError);
}

// Codes files with /contacts: a round trip of label_codes' rows; rows without contact types,
// or of another R, are refused naming the file; a file without /contacts ignores them.
TEST(Codes, ContactsRoundTripAndRefusals) {
  const std::string dir = temp("codes_contacts");
  const PoseSpace space = PoseSpace::load(model_dir());
  const MatrixXfR Z = space.box().sample(11, 0, 24);
  const LabelledSamples s = label_codes(space, Z, 2, {}, ExtraLabels{0, 0.12, 5});
  ASSERT_EQ(s.contacts.rows(), 24);
  ASSERT_EQ(s.contacts.cols(), contact_row_bytes(5));
  const std::string path = dir + "/c.h5";
  create_codes_file(path, model_dir(), space, 30, 4, ExtraLabels{0, 0.12, 5});
  EXPECT_EQ(read_samples_info(path).contact_regions, 5);
  EXPECT_EQ(read_samples(path).size(), 0);
  write_codes_rows(path, 0, s);
  const LabelledSamples back = read_samples(path);
  EXPECT_EQ(back.contact_regions, 5);
  EXPECT_EQ(back.contacts, s.contacts);
  expect_same_data(back, s);
  // Without contact types, or with those of another R (4: the same row size).
  ASSERT_EQ(contact_row_bytes(4), contact_row_bytes(5));
  for (const LabelledSamples& wrong : {label_codes(space, Z.topRows(4), 1),
                                       label_codes(space, Z.topRows(4), 1, {}, ExtraLabels{0, 0.12, 4})}) {
    try {
      write_codes_rows(path, 24, wrong);
      ADD_FAILURE() << "rows with " << wrong.contact_regions << " regions were written";
    } catch (const InvalidArgument& e) {
      EXPECT_NE(std::string(e.what()).find(path), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(read_samples(path).size(), 24);
  // A file without /contacts takes the rows and drops their contact types.
  const std::string plain = dir + "/p.h5";
  create_codes_file(plain, model_dir(), space, 24, 4);
  write_codes_rows(plain, 0, s);
  EXPECT_EQ(read_samples(plain).contacts.size(), 0);
  EXPECT_EQ(read_samples_info(plain).contact_regions, 0);
  EXPECT_THROW(create_codes_file(dir + "/x.h5", model_dir(), space, 4, 4, ExtraLabels{0, 0.12, -1}),
               InvalidArgument);
}

// Pretraining targets: per row the region distances of the decoded mesh (no collision test),
// equal to RegionDistances on PoseSpace::decode of the same codes, whatever the thread count,
// with typed errors for bad codes or options.
TEST(PretrainTargets, AreTheRegionDistancesOfTheDecodedMeshes) {
  const PoseSpace space = PoseSpace::load(model_dir());
  const MatrixXfR Z = space.box().sample(13, 0, 40);
  const MatrixXfR A = region_distance_targets(space, Z, 5, 30, 2);
  ASSERT_EQ(A.rows(), 40);
  ASSERT_EQ(A.cols(), contact_types(5));
  const ContactRegions cr(space.reference(), space.faces(), 5);
  RegionDistanceOptions ro;
  ro.keys = 30;
  const RegionDistances rd(space.reference(), cr, ro);
  const std::vector<Vertices> meshes = space.decode(Z);
  std::vector<float> row(static_cast<size_t>(rd.types()));
  bool varies = false;
  for (int i = 0; i < 40; ++i) {
    rd.targets(meshes[size_t(i)], row.data());
    for (int t = 0; t < rd.types(); ++t) EXPECT_EQ(A(i, t), row[size_t(t)]) << "row " << i << " type " << t;
    varies = varies || A.row(i) != A.row(0);
  }
  EXPECT_TRUE(varies);  // different poses, different distances
  EXPECT_EQ(region_distance_targets(space, Z, 5, 30, 1), A);
  std::atomic<int> calls{0};
  region_distance_targets(space, Z.topRows(7), 5, 30, 2, [&] { ++calls; });
  EXPECT_EQ(calls.load(), 7);
  EXPECT_THROW(region_distance_targets(space, MatrixXfR::Zero(3, Z.cols() + 1), 5, 30), InvalidArgument);
  MatrixXfR nan = Z.topRows(3);
  nan(1, 0) = std::numeric_limits<float>::quiet_NaN();
  EXPECT_THROW(region_distance_targets(space, nan, 5, 30), InvalidArgument);
  EXPECT_THROW(region_distance_targets(space, Z.topRows(3), 0, 30), InvalidArgument);
  EXPECT_THROW(region_distance_targets(space, Z.topRows(3), 5, 1), InvalidArgument);
}

TEST(Decode, WritesTheStoredSamplesAndTheirLabels) {
  const std::string dir = temp("decode");
  AugmentOptions o = options(30);
  augment_samples(model_dir(), dir + "/s.h5", o);
  const LabelledSamples s = read_samples(dir + "/s.h5");
  const PoseSpace space = PoseSpace::load(model_dir());
  decode_samples(model_dir(), dir + "/s.h5", 10, 20, dir + "/out");
  std::ifstream f(dir + "/out/labels.json");
  const nlohmann::json labels = nlohmann::json::parse(f);
  EXPECT_EQ(labels.size(), 10u);
  for (int i = 10; i < 20; ++i) {
    const TriMesh m = read_obj(dir + "/out/" + std::to_string(i) + ".obj");
    EXPECT_EQ(m.F, space.faces());
    const Vertices V = space.decode(s.zall.row(i))[0];
    EXPECT_LT((m.V - V).cwiseAbs().maxCoeff(), 1e-12);  // OBJ keeps doubles round-trip exact
    const nlohmann::json& l = labels.at(std::to_string(i));
    EXPECT_EQ(l.at("colliding").get<bool>(), s.colliding[i] != 0);
    EXPECT_EQ(l.at("pairs").get<int>(), s.pairs[i]);
    EXPECT_EQ(l.at("energy").get<double>(), s.energy[i]);
  }
  EXPECT_FALSE(fs::exists(dir + "/out/9.obj"));
  EXPECT_FALSE(fs::exists(dir + "/out/20.obj"));
}

TEST(Errors, BadInputsAreTypedErrors) {
  const std::string dir = temp("errors");
  AugmentOptions o = options(20);
  EXPECT_THROW(augment_samples(dir + "/no_model", dir + "/x.h5", o), IoError);
  augment_samples(model_dir(), dir + "/s.h5", o);
  // Resuming with other arguments is refused and leaves the file's bytes as they were.
  auto bytes = [](const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    return std::string(std::istreambuf_iterator<char>(in), {});
  };
  const std::string before = bytes(dir + "/s.h5");
  AugmentOptions other = o;
  other.seed = 9;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/s.h5", other), InvalidArgument);
  EXPECT_EQ(bytes(dir + "/s.h5"), before);
  other = o;
  other.samples = 21;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/s.h5", other), InvalidArgument);
  other = o;
  other.shard_count = 2;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/s.h5", other), InvalidArgument);
  EXPECT_EQ(bytes(dir + "/s.h5"), before);
  {
    // The file of a writer that was killed (a copy taken while it is open for writing: HDF5's
    // superblock marks it so) is not touched by a refused rerun either.
    const SamplesFile writing = SamplesFile::open(dir + "/s.h5", true);
    fs::copy_file(dir + "/s.h5", dir + "/killed.h5");
  }
  const std::string killed = bytes(dir + "/killed.h5");
  EXPECT_NE(killed, before);
  EXPECT_THROW(augment_samples(model_dir(), dir + "/killed.h5", other), InvalidArgument);
  EXPECT_EQ(bytes(dir + "/killed.h5"), killed);
  {
    // The output deleted, or replaced by another file, while the run writes it: an IoError, not
    // a success whose labels went to an unlinked file.
    AugmentOptions del = o;
    del.samples = 64;
    del.on_block = [&](std::int64_t, std::int64_t) {
      fs::remove(dir + "/gone.h5");
      return true;
    };
    EXPECT_THROW(augment_samples(model_dir(), dir + "/gone.h5", del), IoError);
    AugmentOptions swap = del;
    swap.on_block = [&](std::int64_t done, std::int64_t) {
      if (done == 16) {  // another file moved into its place
        fs::copy_file(dir + "/s.h5", dir + "/other.h5", fs::copy_options::overwrite_existing);
        fs::rename(dir + "/other.h5", dir + "/swapped.h5");
      }
      return true;
    };
    EXPECT_THROW(augment_samples(model_dir(), dir + "/swapped.h5", swap), IoError);
  }
  // Bad options.
  other = o;
  other.shard_index = 2;
  other.shard_count = 2;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/y.h5", other), InvalidArgument);
  other = o;
  other.samples = 0;
  EXPECT_THROW(augment_samples(model_dir(), dir + "/y.h5", other), InvalidArgument);
  other = o;
  other.shard_index = 0;
  other.shard_count = 40;  // [0, 0): empty shard of 20 samples
  EXPECT_THROW(augment_samples(model_dir(), dir + "/y.h5", other), InvalidArgument);
  EXPECT_FALSE(fs::exists(dir + "/y.h5"));
  // Foreign and missing files.
  {
    std::ofstream f(dir + "/junk.h5");
    f << "not hdf5";
  }
  EXPECT_THROW(read_samples(dir + "/junk.h5"), ParseError);
  EXPECT_THROW(read_samples(dir + "/none.h5"), IoError);
  EXPECT_THROW(augment_samples(model_dir(), dir + "/junk.h5", o), ParseError);
  // Shards that do not tile the run.
  std::vector<std::string> s(3);
  for (int i = 0; i < 3; ++i) {
    AugmentOptions sh = o;
    sh.shard_index = i;
    sh.shard_count = 3;
    s[i] = dir + "/s" + std::to_string(i) + ".h5";
    augment_samples(model_dir(), s[i], sh);
  }
  EXPECT_THROW(merge_samples({s[0], s[2]}, dir + "/m.h5"), InvalidArgument);           // gap
  EXPECT_THROW(merge_samples({s[0], s[1]}, dir + "/m.h5"), InvalidArgument);           // short
  EXPECT_THROW(merge_samples({s[0], s[1], s[1], s[2]}, dir + "/m.h5"), InvalidArgument);  // overlap
  EXPECT_THROW(merge_samples({s[0], s[1], s[2], dir + "/s.h5"}, dir + "/m.h5"), InvalidArgument);
  AugmentOptions seed2 = o;
  seed2.seed = 77;
  seed2.shard_index = 1;
  seed2.shard_count = 3;
  augment_samples(model_dir(), dir + "/t1.h5", seed2);
  EXPECT_THROW(merge_samples({s[0], dir + "/t1.h5", s[2]}, dir + "/m.h5"), InvalidArgument);
  // An incomplete shard.
  AugmentOptions part = o;
  part.shard_index = 1;
  part.shard_count = 3;
  part.block = 2;
  part.on_block = [](std::int64_t, std::int64_t) { return false; };
  augment_samples(model_dir(), dir + "/p1.h5", part);
  EXPECT_THROW(merge_samples({s[0], dir + "/p1.h5", s[2]}, dir + "/m.h5"), InvalidArgument);
  EXPECT_FALSE(fs::exists(dir + "/m.h5"));
  merge_samples({s[0], s[1], s[2]}, dir + "/m.h5");
  EXPECT_EQ(bytes(dir + "/m.h5"), bytes(dir + "/s.h5"));
  // Decode out of range, of a shard's foreign rows, of unfinished rows.
  EXPECT_THROW(decode_samples(model_dir(), dir + "/s.h5", 15, 21, dir + "/d"), InvalidArgument);
  EXPECT_THROW(decode_samples(model_dir(), dir + "/s.h5", 5, 5, dir + "/d"), InvalidArgument);
  EXPECT_THROW(decode_samples(model_dir(), dir + "/s.h5", -1, 3, dir + "/d"), InvalidArgument);
  EXPECT_THROW(decode_samples(model_dir(), s[1], 0, 3, dir + "/d"), InvalidArgument);
  EXPECT_THROW(decode_samples(model_dir(), dir + "/p1.h5", 6, 12, dir + "/d"), InvalidArgument);
  EXPECT_THROW(decode_samples(dir + "/no_model", dir + "/s.h5", 0, 3, dir + "/d"), IoError);
}

// ---- through the command line ----

namespace {

using lcol::test::CmdResult;
using lcol::test::expect_one_line_error;
CmdResult cli(const std::string& args) { return lcol::test::run_cli(args); }

}  // namespace

TEST(Cli, AugmentMergeDecode) {
  const std::string dir = temp("cli"), m = model_dir();
  const std::string common = "--model " + m + " --samples 30 --seed 5 --threads 2 --block 8";
  CmdResult r = cli("augment " + common + " --out " + dir + "/all.h5");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_NE(r.out.find("samples/s"), std::string::npos) << r.out;
  for (int i = 0; i < 2; ++i) {
    r = cli("augment " + common + " --shard " + std::to_string(i) + "/2 --out " + dir + "/s" +
            std::to_string(i) + ".h5");
    ASSERT_EQ(r.status, 0) << r.out;
  }
  r = cli("merge --out " + dir + "/m.h5 " + dir + "/s1.h5 " + dir + "/s0.h5");
  ASSERT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(bytes(dir + "/m.h5"), bytes(dir + "/all.h5"));
  // Same as the library with the same arguments.
  AugmentOptions o = options(30);
  augment_samples(m, dir + "/lib.h5", o);
  EXPECT_EQ(bytes(dir + "/lib.h5"), bytes(dir + "/all.h5"));
  r = cli("decode --model " + m + " --data " + dir + "/m.h5 --indices 3:6 --out " + dir + "/meshes");
  ASSERT_EQ(r.status, 0) << r.out;
  for (int i = 3; i < 6; ++i) EXPECT_TRUE(fs::exists(dir + "/meshes/" + std::to_string(i) + ".obj"));
  EXPECT_TRUE(fs::exists(dir + "/meshes/labels.json"));
  // Decoded again into the same folder, other indices: the earlier meshes go, a user's file stays.
  { std::ofstream(dir + "/meshes/7.txt") << "mine\n"; }
  r = cli("decode --model " + m + " --data " + dir + "/m.h5 --indices 5:7 --out " + dir + "/meshes");
  ASSERT_EQ(r.status, 0) << r.out;
  for (int i = 3; i < 8; ++i)
    EXPECT_EQ(fs::exists(dir + "/meshes/" + std::to_string(i) + ".obj"), i == 5 || i == 6) << i;
  EXPECT_TRUE(fs::exists(dir + "/meshes/7.txt"));
  for (const char* c : {"augment", "merge", "decode"}) EXPECT_EQ(cli(std::string(c) + " --help").status, 0);
}

// augment --contacts R through the CLI (the library's bytes); R < 1 is a one-line error.
TEST(Cli, AugmentContacts) {
  const std::string dir = temp("cli_contacts"), m = model_dir();
  const std::string common = "--model " + m + " --samples 20 --seed 5 --threads 2 --block 16";
  const CmdResult r = cli("augment " + common + " --contacts 3 --out " + dir + "/c.h5");
  ASSERT_EQ(r.status, 0) << r.out;
  AugmentOptions o = options(20);
  o.contact_regions = 3;
  augment_samples(m, dir + "/lib.h5", o);
  EXPECT_EQ(bytes(dir + "/lib.h5"), bytes(dir + "/c.h5"));
  EXPECT_EQ(read_samples_info(dir + "/c.h5").contact_regions, 3);
  expect_one_line_error("augment " + common + " --contacts 0 --out " + dir + "/z.h5");
  expect_one_line_error("augment " + common + " --contacts -2 --out " + dir + "/z.h5");
  EXPECT_FALSE(fs::exists(dir + "/z.h5"));
  // Resuming with another R.
  expect_one_line_error("augment " + common + " --contacts 4 --out " + dir + "/c.h5");
  const CmdResult h = cli("augment --help");
  EXPECT_NE(h.out.find("--contacts"), std::string::npos) << h.out;
}

TEST(Cli, KilledRunResumesToTheSameFile) {
  const std::string dir = temp("cli_kill"), m = model_dir();
  const std::string args = "--model " + m + " --samples 3000 --seed 2 --threads 1 --block 16";
  ASSERT_EQ(cli("augment " + args + " --out " + dir + "/full.h5").status, 0);
  // kill -9 once the file holds a few blocks.
  const std::string out = dir + "/k.h5";
  std::vector<std::string> argv = {LCOL_CLI, "augment", "--model", m, "--samples", "3000",
                                   "--seed", "2", "--threads", "1", "--block", "16", "--out", out};
  std::vector<char*> cargv;
  for (auto& a : argv) cargv.push_back(a.data());
  cargv.push_back(nullptr);
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, LCOL_CLI, nullptr, nullptr, cargv.data(), environ), 0);
  const auto t0 = std::chrono::steady_clock::now();
  bool killed = false;
  while (std::chrono::steady_clock::now() - t0 < std::chrono::seconds(60)) {
    int st = 0;
    if (waitpid(pid, &st, WNOHANG) == pid) break;  // finished before we could kill it
    std::int64_t done = 0;
    try {
      if (fs::exists(out)) done = read_samples_info(out).done;
    } catch (const Error&) {  // open for writing by the child: retry
    }
    if (done >= 32) {
      kill(pid, SIGKILL);
      waitpid(pid, &st, 0);
      killed = true;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (killed) {
    const SamplesInfo in = read_samples_info(out);
    killed = in.done < 3000;  // else it had finished its last block already
    EXPECT_EQ(in.done % 16 == 0 || !killed, true) << in.done;
    if (!killed) std::printf("note: the run finished before it was killed\n");
  }
  const CmdResult r = cli("augment " + args + " --out " + out);
  ASSERT_EQ(r.status, 0) << r.out;
  if (killed) {
    EXPECT_NE(r.out.find("resumed at row"), std::string::npos) << r.out;
  }
  EXPECT_EQ(bytes(out), bytes(dir + "/full.h5"));
}

TEST(Cli, BadInputsGiveOneLineErrors) {
  const std::string dir = temp("cli_errors"), m = model_dir();
  const std::string common = "--model " + m + " --samples 12 --seed 1";
  ASSERT_EQ(cli("augment " + common + " --out " + dir + "/s.h5").status, 0);
  ASSERT_EQ(cli("augment " + common + " --shard 0/2 --out " + dir + "/a.h5").status, 0);
  expect_one_line_error("augment --model " + dir + "/none --samples 12 --seed 1 --out " + dir + "/x.h5");
  expect_one_line_error("augment --model " + m + " --samples 12 --seed 2 --out " + dir + "/s.h5");
  expect_one_line_error("augment " + common + " --shard 2/2 --out " + dir + "/y.h5");
  expect_one_line_error("merge --out " + dir + "/m.h5 " + dir + "/a.h5");
  expect_one_line_error("merge --out " + dir + "/m.h5 " + dir + "/a.h5 " + dir + "/s.h5");
  expect_one_line_error("decode --model " + m + " --data " + dir + "/s.h5 --indices 10:13 --out " + dir + "/d");
  expect_one_line_error("decode --model " + m + " --data " + dir + "/none.h5 --indices 0:1 --out " + dir + "/d");
  // More samples than the disk holds: refused before the file (allocated at creation) is made.
  const CmdResult big = cli("augment --model " + m + " --samples 100000000000000 --seed 1 --out " + dir + "/big.h5");
  EXPECT_EQ(big.status, 1) << big.out;
  EXPECT_NE(big.out.find("GB free"), std::string::npos) << big.out;
  EXPECT_FALSE(fs::exists(dir + "/big.h5.tmp"));
}

// The same family in other units: ACAP features do not see a uniform scale, so the embedding
// and the scaling are byte-identical and only reference.obj differs. That is another model
// (its meshes are 1024 times larger); a file written before the fingerprint covered the
// reference (embedding.pt alone) is still accepted, and resumed, under the model it names.
TEST(Cli, TheSameFamilyInOtherUnitsIsAnotherModel) {
  const std::string dir = temp("cli_units"), m = model_dir(), mm = dir + "/model_x1024";
  fs::copy(m, mm, fs::copy_options::recursive);
  const TriMesh ref = read_mesh(m + "/reference.obj");
  write_obj(mm + "/reference.obj", Vertices(1024.0 * ref.V), ref.F);
  EXPECT_EQ(bytes(m + "/embedding.pt"), bytes(mm + "/embedding.pt"));
  EXPECT_EQ(model_fingerprints(m).legacy, model_fingerprints(mm).legacy);
  ASSERT_NE(model_fingerprint(m), model_fingerprint(mm));
  ASSERT_EQ(cli("augment --model " + m + " --samples 30 --seed 3 --out " + dir + "/a.h5").status, 0);
  expect_one_line_error("decode --model " + mm + " --data " + dir + "/a.h5 --indices 0:2 --out " + dir + "/d");
  expect_one_line_error("train-detector --model " + mm + " --data " + dir + "/a.h5 --epochs 1 --out " + dir + "/x.pt");
  // A legacy file: its fingerprint attribute rewritten to embedding.pt's hash alone.
  ASSERT_EQ(cli("augment --model " + m + " --samples 30 --seed 4 --shard 0/1 --out " + dir + "/old.h5").status, 0);
  const std::string legacy = model_fingerprints(m).legacy;
  {
    const hid_t f = H5Fopen((dir + "/old.h5").c_str(), H5F_ACC_RDWR, H5P_DEFAULT);
    ASSERT_GE(f, 0);
    const hid_t a = H5Aopen(f, "model_fingerprint", H5P_DEFAULT);
    ASSERT_GE(a, 0);
    const hid_t t = H5Aget_type(a);
    ASSERT_EQ(H5Tget_size(t), legacy.size());
    ASSERT_GE(H5Awrite(a, t, legacy.data()), 0);
    H5Tclose(t);
    H5Aclose(a);
    H5Fclose(f);
  }
  EXPECT_EQ(read_samples_info(dir + "/old.h5").model_fingerprint, legacy);
  EXPECT_EQ(model_fingerprints(m).kept_by(legacy), legacy);
  EXPECT_EQ(model_fingerprints(m).kept_by("0123456789abcdef"), model_fingerprint(m));
  EXPECT_FALSE(model_fingerprints(m).matches("0123456789abcdef"));
  const CmdResult d = cli("decode --model " + m + " --data " + dir + "/old.h5 --indices 0:2 --out " + dir + "/d");
  EXPECT_EQ(d.status, 0) << d.out;
  const CmdResult t = cli("train-detector --model " + m + " --data " + dir + "/old.h5 --epochs 1 --out " + dir + "/y.pt");
  EXPECT_EQ(t.status, 0) << t.out;
  // Rerunning augment on it (a resume) keeps its fingerprint.
  const CmdResult r = cli("augment --model " + m + " --samples 30 --seed 4 --shard 0/1 --out " + dir + "/old.h5");
  EXPECT_EQ(r.status, 0) << r.out;
  EXPECT_EQ(read_samples_info(dir + "/old.h5").model_fingerprint, legacy);
}

// A dataset labelled with another model (same sizes, other weights) and a truncated file are
// refused by every command that reads them, with one line and a non-zero exit.
TEST(Cli, ForeignModelAndTruncatedFilesAreOneLineErrors) {
  const std::string dir = temp("cli_foreign"), m = model_dir();
  const std::string other = make_model(1, "model_other");
  ASSERT_NE(model_fingerprint(other), model_fingerprint(m));
  ASSERT_EQ(cli("augment --model " + m + " --samples 40 --seed 3 --out " + dir + "/a.h5").status, 0);
  expect_one_line_error("decode --model " + other + " --data " + dir + "/a.h5 --indices 0:2 --out " + dir + "/d");
  expect_one_line_error("train-detector --model " + other + " --data " + dir + "/a.h5 --epochs 1 --out " + dir + "/x.pt");
  EXPECT_FALSE(fs::exists(dir + "/x.pt"));
  // Truncated copies (half, and the first 1000 bytes).
  const std::string all = bytes(dir + "/a.h5");
  for (size_t keep : {all.size() / 2, size_t(1000)}) {
    const std::string t = dir + "/t" + std::to_string(keep) + ".h5";
    {
      std::ofstream f(t, std::ios::binary);
      f.write(all.data(), std::streamsize(keep));
    }
    EXPECT_THROW(read_samples(t), Error) << keep;
    // Only the writer is told to remove a damaged file; a reader's input is not its to remove.
    const CmdResult rd = cli("decode --model " + m + " --data " + t + " --indices 0:2 --out " + dir + "/d3");
    EXPECT_EQ(rd.out.find("remove it"), std::string::npos) << rd.out;
    expect_one_line_error("train-detector --model " + m + " --data " + t + " --epochs 1 --out " + dir + "/y.pt");
    expect_one_line_error("decode --model " + m + " --data " + t + " --indices 0:2 --out " + dir + "/d2");
    expect_one_line_error("augment --model " + m + " --samples 40 --seed 3 --out " + t);
    expect_one_line_error("merge --out " + dir + "/m.h5 " + t);
  }
  EXPECT_FALSE(fs::exists(dir + "/y.pt"));
  // A file another process is writing (its HDF5 writer holds an exclusive flock on it; here
  // the test holds one): in use, not damaged, and never "remove it" (a second augment on a
  // live run's output). The child runs with HDF5's file locks on (this process turned them
  // off for its own reasons, above).
  {
    const int fd = ::open((dir + "/a.h5").c_str(), O_RDONLY);
    ASSERT_GE(fd, 0);
    ASSERT_EQ(::flock(fd, LOCK_EX), 0);
    CmdResult busy;
    {
      const std::string cmd = "HDF5_USE_FILE_LOCKING=TRUE " + std::string(LCOL_CLI) + " augment --model " + m +
                              " --samples 40 --seed 3 --out " + dir + "/a.h5 2>&1";
      FILE* p = popen(cmd.c_str(), "r");
      ASSERT_NE(p, nullptr);
      char buf[4096];
      size_t n;
      while ((n = fread(buf, 1, sizeof buf, p)) > 0) busy.out.append(buf, n);
      const int st = pclose(p);
      busy.status = WIFEXITED(st) ? WEXITSTATUS(st) : 128;
    }
    EXPECT_NE(busy.status, 0) << busy.out;
    EXPECT_NE(busy.out.find("in use by another process"), std::string::npos) << busy.out;
    EXPECT_EQ(busy.out.find("remove it"), std::string::npos) << busy.out;
    ::close(fd);
  }
  EXPECT_NO_THROW(read_samples(dir + "/a.h5"));  // untouched
}
