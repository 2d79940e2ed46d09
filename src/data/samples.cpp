// Samples files: layout, attributes, reading, merging (see samples.h).
#include "data/samples.h"

#include <fcntl.h>
#include <sys/file.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <cstring>
#include <mutex>

#include "collision/clearance.h"
#include "collision/contacts.h"
#include "data/samples_file.h"
#include "mesh/errors.h"
#include "mesh/input_file.h"

namespace lcol {

namespace fs = std::filesystem;

namespace h5 {
// HDF5's automatic error printing is per thread in thread-safe builds (augment runs in a
// worker thread of the CLI): switch it off once in every thread that touches a file.
// A failed call leaves its error stack (strings HDF5 allocated) on the thread until the next
// API call, and Debian's HDF5 1.10 does not free it when the thread ends (LeakSanitizer
// found it after a damaged file in augment's worker): clear it when the thread exits.
void quiet() {
  struct ClearAtExit {
    ~ClearAtExit() { H5Eclear2(H5E_DEFAULT); }
  };
  thread_local bool done = false;
  thread_local ClearAtExit clear_at_exit;
  (void)clear_at_exit;
  if (!done) {
    H5Eset_auto2(H5E_DEFAULT, nullptr, nullptr);
    done = true;
  }
}
}  // namespace h5

namespace {

constexpr const char* kFormat = "lcollision-samples-1";
// Fixed chunk shapes (rows; capped by the dataset's rows): the layout depends on the file's
// row count only, so equal runs give equal bytes.
constexpr std::int64_t kChunkRows1 = 4096;   // 1-D datasets
constexpr std::int64_t kChunkRows2 = 1024;   // zall, domain_energy
constexpr std::int64_t kChunkRowsV = 16;     // vertex_energy
constexpr std::int64_t kChunkRowsC = 4096;   // contacts (a few bytes per row)

[[noreturn]] void fail_io(const std::string& path, const std::string& what) { throw IoError(path, what); }

h5::Id make_dataset(const std::string& path, hid_t file, const char* name, hid_t type,
                    std::int64_t rows, std::int64_t cols, std::int64_t chunk_rows) {
  const int rank = cols > 0 ? 2 : 1;
  const hsize_t dims[2] = {hsize_t(rows), hsize_t(std::max<std::int64_t>(cols, 1))};
  const hsize_t chunk[2] = {hsize_t(std::max<std::int64_t>(1, std::min(rows, chunk_rows))), dims[1]};
  h5::Id space(H5Screate_simple(rank, dims, nullptr), H5Sclose);
  h5::Id dcpl(H5Pcreate(H5P_DATASET_CREATE), H5Pclose);
  if (!space || !dcpl) fail_io(path, "HDF5: cannot create dataspace");
  if (rows > 0) {
    // Every chunk allocated and zero-filled at creation: later writes touch raw data only.
    H5Pset_chunk(dcpl.get(), rank, chunk);
    H5Pset_alloc_time(dcpl.get(), H5D_ALLOC_TIME_EARLY);
    H5Pset_fill_time(dcpl.get(), H5D_FILL_TIME_ALLOC);
  }
  H5Pset_obj_track_times(dcpl.get(), 0);
  h5::Id d(H5Dcreate2(file, name, type, space.get(), H5P_DEFAULT, dcpl.get(), H5P_DEFAULT),
           H5Dclose);
  if (!d) fail_io(path, std::string("HDF5: cannot create dataset ") + name);
  return d;
}

void write_attr(const std::string& path, hid_t obj, const char* name, hid_t ftype, hid_t mtype,
                const void* value) {
  h5::Id space(H5Screate(H5S_SCALAR), H5Sclose);
  h5::Id a(H5Acreate2(obj, name, ftype, space.get(), H5P_DEFAULT, H5P_DEFAULT), H5Aclose);
  if (!a || H5Awrite(a.get(), mtype, value) < 0)
    fail_io(path, std::string("HDF5: cannot write attribute ") + name);
}

void write_string_attr(const std::string& path, hid_t obj, const char* name, const std::string& v) {
  h5::Id t(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(t.get(), std::max<size_t>(1, v.size()));
  H5Tset_strpad(t.get(), H5T_STR_NULLPAD);
  std::string buf = v;
  buf.resize(std::max<size_t>(1, v.size()), '\0');
  write_attr(path, obj, name, t.get(), t.get(), buf.data());
}

template <class T>
T read_attr(const std::string& path, hid_t obj, const char* name, hid_t mtype) {
  if (H5Aexists(obj, name) <= 0) throw ParseError(path, 0, std::string("missing attribute ") + name);
  h5::Id a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
  T v{};
  if (!a || H5Aread(a.get(), mtype, &v) < 0)
    throw ParseError(path, 0, std::string("unreadable attribute ") + name);
  return v;
}

std::string read_string_attr(const std::string& path, hid_t obj, const char* name) {
  if (H5Aexists(obj, name) <= 0) throw ParseError(path, 0, std::string("missing attribute ") + name);
  h5::Id a(H5Aopen(obj, name, H5P_DEFAULT), H5Aclose);
  h5::Id t(a ? H5Aget_type(a.get()) : -1, H5Tclose);
  if (!t || H5Tget_class(t.get()) != H5T_STRING || H5Tis_variable_str(t.get()) > 0)
    throw ParseError(path, 0, std::string("attribute ") + name + " is not a fixed-length string");
  const size_t n = H5Tget_size(t.get());
  std::string s(n, '\0');
  h5::Id m(H5Tcopy(H5T_C_S1), H5Tclose);
  H5Tset_size(m.get(), n);
  H5Tset_strpad(m.get(), H5T_STR_NULLPAD);
  if (H5Aread(a.get(), m.get(), s.data()) < 0)
    throw ParseError(path, 0, std::string("unreadable attribute ") + name);
  s.resize(std::strlen(s.c_str()));
  return s;
}

h5::Id open_dataset(const std::string& path, hid_t file, const char* name, std::int64_t rows,
                    std::int64_t cols) {
  if (H5Lexists(file, name, H5P_DEFAULT) <= 0)
    throw ParseError(path, 0, std::string("missing dataset /") + name);
  h5::Id d(H5Dopen2(file, name, H5P_DEFAULT), H5Dclose);
  h5::Id s(d ? H5Dget_space(d.get()) : -1, H5Sclose);
  if (!s) throw ParseError(path, 0, std::string("unreadable dataset /") + name);
  hsize_t dims[2] = {0, 0};
  const int rank = H5Sget_simple_extent_ndims(s.get());
  H5Sget_simple_extent_dims(s.get(), dims, nullptr);
  const int want = cols > 0 ? 2 : 1;
  if (rank != want || std::int64_t(dims[0]) != rows || (want == 2 && std::int64_t(dims[1]) != cols))
    throw ParseError(path, 0, std::string("dataset /") + name + " has shape [" +
                                  std::to_string(dims[0]) + (rank == 2 ? ", " + std::to_string(dims[1]) : "") +
                                  "], expected [" + std::to_string(rows) +
                                  (want == 2 ? ", " + std::to_string(cols) : "") + "]");
  return d;
}

// Row range [begin, begin + n) of a dataset with `cols` columns (0: 1-D).
struct Slab {
  h5::Id file_space, mem_space;
  Slab(const std::string& path, hid_t d, std::int64_t begin, std::int64_t n, std::int64_t cols) {
    file_space = h5::Id(H5Dget_space(d), H5Sclose);
    const int rank = cols > 0 ? 2 : 1;
    const hsize_t start[2] = {hsize_t(begin), 0}, count[2] = {hsize_t(n), hsize_t(std::max<std::int64_t>(cols, 1))};
    if (!file_space ||
        H5Sselect_hyperslab(file_space.get(), H5S_SELECT_SET, start, nullptr, count, nullptr) < 0)
      fail_io(path, "HDF5: bad row range");
    mem_space = h5::Id(H5Screate_simple(rank, count, nullptr), H5Sclose);
  }
};

void write_slab(const std::string& path, const h5::Id& d, hid_t mtype, std::int64_t begin,
                std::int64_t n, std::int64_t cols, const void* data) {
  if (n <= 0) return;
  Slab s(path, d.get(), begin, n, cols);
  if (H5Dwrite(d.get(), mtype, s.mem_space.get(), s.file_space.get(), H5P_DEFAULT, data) < 0)
    fail_io(path, "HDF5: write failed");
}

void read_slab(const std::string& path, const h5::Id& d, hid_t mtype, std::int64_t begin,
               std::int64_t n, std::int64_t cols, void* data) {
  if (n <= 0) return;
  Slab s(path, d.get(), begin, n, cols);
  if (H5Dread(d.get(), mtype, s.mem_space.get(), s.file_space.get(), H5P_DEFAULT, data) < 0)
    throw ParseError(path, 0, "HDF5: read failed");
}

}  // namespace

void SampleRows::resize(std::int64_t n, int L, int K) {
  zall.resize(n, L);
  domain_energy.resize(n, K);
  energy.resize(n);
  pairs.resize(n);
  colliding.assign(size_t(n), 0);
}

std::int64_t SamplesFile::vertex_energy_rows() const {
  return std::clamp<std::int64_t>(info_.vertex_energy_samples - info_.first, 0, info_.rows);
}

namespace {

// Does another process hold a lock on PATH? HDF5 flocks every file it opens (unless
// HDF5_USE_FILE_LOCKING=FALSE), exclusively for writing: a file another run is writing
// cannot be opened for writing, and is busy, not damaged.
bool locked_elsewhere(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_NONBLOCK | O_CLOEXEC);  // never waits on a FIFO
  if (fd < 0) return false;
  const bool busy = ::flock(fd, LOCK_SH | LOCK_NB) != 0 && errno == EWOULDBLOCK;
  ::close(fd);  // releases our lock, if we got one
  return busy;
}

}  // namespace

SamplesFile SamplesFile::create(const std::string& path, const SamplesInfo& info) {
  h5::quiet();
  SamplesFile f;
  f.path_ = path;
  f.tmp_ = path + ".tmp";
  f.info_ = info;
  f.info_.done = 0;
  f.info_.first_missing = info.rows > 0 ? 0 : -1;
  std::error_code ec;
  const fs::path parent = fs::path(path).parent_path();
  if (!parent.empty() && !fs::is_directory(parent, ec))
    throw IoError(path, "folder " + parent.string() + " does not exist");
  {
    // Every chunk is allocated at creation: refuse a file the disk cannot hold before
    // writing gigabytes of zeros (augment --samples 1e8 wrote a 7.6 GB .tmp in seconds).
    const double row = 4.0 * info.latent_dim + 4.0 * info.z0 + 8 + 4 + 1 + 1 +
                       (info.clearance_points > 0 ? 4 : 0) +
                       (info.contact_regions > 0 ? double(contact_row_bytes(info.contact_regions)) : 0);
    const double need = row * double(info.rows) + 4.0 * double(info.vertices) * double(f.vertex_energy_rows());
    const fs::space_info sp = fs::space(parent.empty() ? fs::path(".") : parent, ec);
    if (!ec && need > double(sp.available)) {
      char msg[160];
      std::snprintf(msg, sizeof msg, "needs about %.3g GB for %lld rows, the disk has %.3g GB free", need / 1e9,
                    (long long)info.rows, double(sp.available) / 1e9);
      throw IoError(path, msg);
    }
  }
  f.file_ = h5::Id(H5Fcreate(f.tmp_.c_str(), H5F_ACC_TRUNC, H5P_DEFAULT, H5P_DEFAULT), H5Fclose);
  if (!f.file_) {
    if (locked_elsewhere(f.tmp_))  // another run is creating the same file
      throw IoError(f.tmp_, "in use by another process (another run writing it?); wait for it to end");
    throw IoError(f.tmp_, "cannot create HDF5 file");
  }
  const hid_t root = f.file_.get();
  write_string_attr(path, root, "format", kFormat);
  write_attr(path, root, "seed", H5T_STD_U64LE, H5T_NATIVE_UINT64, &info.seed);
  write_attr(path, root, "first", H5T_STD_I64LE, H5T_NATIVE_INT64, &info.first);
  write_attr(path, root, "total", H5T_STD_I64LE, H5T_NATIVE_INT64, &info.total);
  write_attr(path, root, "latent_dim", H5T_STD_I32LE, H5T_NATIVE_INT, &info.latent_dim);
  write_attr(path, root, "z0", H5T_STD_I32LE, H5T_NATIVE_INT, &info.z0);
  write_attr(path, root, "vertices", H5T_STD_I32LE, H5T_NATIVE_INT, &info.vertices);
  write_string_attr(path, root, "model_fingerprint", info.model_fingerprint);
  write_attr(path, root, "vertex_energy_samples", H5T_STD_I64LE, H5T_NATIVE_INT64,
             &info.vertex_energy_samples);
  // Augment's files carry no source attribute (their bytes stay what they always were).
  if (!info.source.empty() && info.source != "uniform")
    write_string_attr(path, root, "source", info.source);
  if (info.clearance_points > 0) {
    write_attr(path, root, "clearance_points", H5T_STD_I32LE, H5T_NATIVE_INT, &info.clearance_points);
    write_attr(path, root, "clearance_exclusion", H5T_IEEE_F64LE, H5T_NATIVE_DOUBLE,
               &info.clearance_exclusion);
  }
  if (info.contact_regions > 0)
    write_attr(path, root, "contact_regions", H5T_STD_I32LE, H5T_NATIVE_INT, &info.contact_regions);
  const std::int64_t M = info.rows;
  f.zall_ = make_dataset(path, root, "zall", H5T_IEEE_F32LE, M, info.latent_dim, kChunkRows2);
  f.domain_ = make_dataset(path, root, "domain_energy", H5T_IEEE_F32LE, M, info.z0, kChunkRows2);
  f.energy_ = make_dataset(path, root, "energy", H5T_IEEE_F64LE, M, 0, kChunkRows1);
  f.pairs_ = make_dataset(path, root, "pairs", H5T_STD_I32LE, M, 0, kChunkRows1);
  f.colliding_ = make_dataset(path, root, "colliding", H5T_STD_U8LE, M, 0, kChunkRows1);
  f.done_ = make_dataset(path, root, "done", H5T_STD_U8LE, M, 0, kChunkRows1);
  const std::int64_t S = f.vertex_energy_rows();
  if (info.vertex_energy_samples > 0)
    f.vertex_ = make_dataset(path, root, "vertex_energy", H5T_IEEE_F32LE, S, info.vertices, kChunkRowsV);
  if (info.clearance_points > 0)
    f.clearance_ = make_dataset(path, root, "clearance", H5T_IEEE_F32LE, M, 0, kChunkRows1);
  if (info.contact_regions > 0)
    f.contacts_ = make_dataset(path, root, "contacts", H5T_STD_U8LE, M, contact_row_bytes(info.contact_regions),
                               kChunkRowsC);
  f.flush();
  return f;
}

SamplesFile SamplesFile::open(const std::string& path, bool write) {
  h5::quiet();
  std::error_code ec;
  if (!fs::exists(path, ec)) throw IoError(path, "no such file");
  // HDF5 opens by name and would wait forever on a FIFO. The file is opened without blocking
  // and checked on that descriptor first (mesh/input_file.h: a special file or a folder is
  // refused), and HDF5 then opens that same file through /proc/self/fd/N, so another file
  // swapped in under the name in between is never what gets read.
  const InputFile checked(path, "an HDF5 samples file");
  const std::string by_fd = "/proc/self/fd/" + std::to_string(::fileno(checked.get()));
  std::error_code proc_ec;
  const std::string& name = fs::exists(by_fd, proc_ec) ? by_fd : path;  // no /proc: the name
  if (H5Fis_hdf5(name.c_str()) <= 0) throw ParseError(path, 0, "not an HDF5 file");
  SamplesFile f;
  f.path_ = path;
  f.file_ = h5::Id(H5Fopen(name.c_str(), write ? H5F_ACC_RDWR : H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
  if (!f.file_) {
    // A file another process is writing (its writer holds the lock) is busy, not damaged.
    if (locked_elsewhere(name))
      throw IoError(path, "in use by another process (another run writing it?); wait for it to end");
    // A file HDF5 cannot even read is damaged (typically truncated), not busy.
    const h5::Id probe(H5Fopen(name.c_str(), H5F_ACC_RDONLY, H5P_DEFAULT), H5Fclose);
    if (!probe)
      throw ParseError(path, 0, write ? "damaged HDF5 file (truncated or overwritten?); remove it to start over"
                                      : "damaged HDF5 file (truncated or overwritten?)");
    throw IoError(path, "cannot open HDF5 file for writing (in use by another process?)");
  }
  const hid_t root = f.file_.get();
  const std::string format = H5Aexists(root, "format") > 0 ? read_string_attr(path, root, "format") : "";
  if (format != kFormat)
    throw ParseError(path, 0, "not a samples file (format \"" + format + "\", expected \"" + kFormat + "\")");
  SamplesInfo& in = f.info_;
  in.seed = read_attr<std::uint64_t>(path, root, "seed", H5T_NATIVE_UINT64);
  in.first = read_attr<std::int64_t>(path, root, "first", H5T_NATIVE_INT64);
  in.total = read_attr<std::int64_t>(path, root, "total", H5T_NATIVE_INT64);
  in.latent_dim = read_attr<int>(path, root, "latent_dim", H5T_NATIVE_INT);
  in.z0 = read_attr<int>(path, root, "z0", H5T_NATIVE_INT);
  in.vertices = read_attr<int>(path, root, "vertices", H5T_NATIVE_INT);
  in.model_fingerprint = read_string_attr(path, root, "model_fingerprint");
  in.vertex_energy_samples = read_attr<std::int64_t>(path, root, "vertex_energy_samples", H5T_NATIVE_INT64);
  in.source = H5Aexists(root, "source") > 0 ? read_string_attr(path, root, "source") : "uniform";
  if (H5Aexists(root, "clearance_points") > 0) {
    in.clearance_points = read_attr<int>(path, root, "clearance_points", H5T_NATIVE_INT);
    in.clearance_exclusion = read_attr<double>(path, root, "clearance_exclusion", H5T_NATIVE_DOUBLE);
    if (in.clearance_points <= 0 || !(in.clearance_exclusion >= 0))
      throw ParseError(path, 0, "bad clearance attributes (points " + std::to_string(in.clearance_points) +
                                    ", exclusion " + std::to_string(in.clearance_exclusion) + ")");
  }
  if (H5Aexists(root, "contact_regions") > 0) {
    in.contact_regions = read_attr<int>(path, root, "contact_regions", H5T_NATIVE_INT);
    if (in.contact_regions <= 0 || in.contact_regions > kMaxContactRegions)
      throw ParseError(path, 0, "bad contact_regions attribute " + std::to_string(in.contact_regions));
  }
  if (in.source != "uniform" && in.source != kCodesSource)
    throw ParseError(path, 0, "unknown source \"" + in.source + "\" (expected uniform or codes)");
  if (H5Lexists(root, "done", H5P_DEFAULT) <= 0) throw ParseError(path, 0, "missing dataset /done");
  {
    h5::Id d(H5Dopen2(root, "done", H5P_DEFAULT), H5Dclose);
    h5::Id s(d ? H5Dget_space(d.get()) : -1, H5Sclose);
    hsize_t dims[1] = {0};
    if (!s || H5Sget_simple_extent_ndims(s.get()) != 1) throw ParseError(path, 0, "bad dataset /done");
    H5Sget_simple_extent_dims(s.get(), dims, nullptr);
    in.rows = std::int64_t(dims[0]);
  }
  if (in.latent_dim <= 0 || in.z0 <= 0 || in.vertices <= 0 || in.total <= 0 || in.first < 0 ||
      in.first + in.rows > in.total)
    throw ParseError(path, 0, "inconsistent attributes (first " + std::to_string(in.first) +
                                  ", rows " + std::to_string(in.rows) + ", total " +
                                  std::to_string(in.total) + ")");
  f.open_datasets();
  const std::vector<std::uint8_t> done = f.read_done();
  in.done = std::count(done.begin(), done.end(), std::uint8_t(1));
  const auto it = std::find(done.begin(), done.end(), std::uint8_t(0));
  in.first_missing = it == done.end() ? -1 : std::int64_t(it - done.begin());
  return f;
}

void SamplesFile::open_datasets() {
  const hid_t root = file_.get();
  const SamplesInfo& in = info_;
  zall_ = open_dataset(path_, root, "zall", in.rows, in.latent_dim);
  domain_ = open_dataset(path_, root, "domain_energy", in.rows, in.z0);
  energy_ = open_dataset(path_, root, "energy", in.rows, 0);
  pairs_ = open_dataset(path_, root, "pairs", in.rows, 0);
  colliding_ = open_dataset(path_, root, "colliding", in.rows, 0);
  done_ = open_dataset(path_, root, "done", in.rows, 0);
  if (in.vertex_energy_samples > 0)
    vertex_ = open_dataset(path_, root, "vertex_energy", vertex_energy_rows(), in.vertices);
  if (in.clearance_points > 0) clearance_ = open_dataset(path_, root, "clearance", in.rows, 0);
  if (in.contact_regions > 0)
    contacts_ = open_dataset(path_, root, "contacts", in.rows, contact_row_bytes(in.contact_regions));
}

void SamplesFile::write_rows(std::int64_t begin, const SampleRows& r) {
  const std::int64_t n = r.zall.rows();
  if (begin < 0 || begin + n > info_.rows) throw InvalidArgument(path_ + ": rows out of range");
  write_slab(path_, zall_, H5T_NATIVE_FLOAT, begin, n, info_.latent_dim, r.zall.data());
  write_slab(path_, domain_, H5T_NATIVE_FLOAT, begin, n, info_.z0, r.domain_energy.data());
  write_slab(path_, energy_, H5T_NATIVE_DOUBLE, begin, n, 0, r.energy.data());
  write_slab(path_, pairs_, H5T_NATIVE_INT, begin, n, 0, r.pairs.data());
  write_slab(path_, colliding_, H5T_NATIVE_UINT8, begin, n, 0, r.colliding.data());
  if (info_.clearance_points > 0) {
    if (r.clearance.size() != n) throw InvalidArgument(path_ + ": missing clearances");
    write_slab(path_, clearance_, H5T_NATIVE_FLOAT, begin, n, 0, r.clearance.data());
  }
  if (info_.contact_regions > 0) {
    const int C = contact_row_bytes(info_.contact_regions);
    if (r.contacts.rows() != n || r.contacts.cols() != C) throw InvalidArgument(path_ + ": missing contact types");
    write_slab(path_, contacts_, H5T_NATIVE_UINT8, begin, n, C, r.contacts.data());
  }
  const std::int64_t nv = std::clamp<std::int64_t>(vertex_energy_rows() - begin, 0, n);
  if (nv > 0) {
    if (r.vertex_energy.rows() < nv) throw InvalidArgument(path_ + ": missing vertex energies");
    write_slab(path_, vertex_, H5T_NATIVE_FLOAT, begin, nv, info_.vertices, r.vertex_energy.data());
  }
}

void SamplesFile::mark_done(std::int64_t begin, std::int64_t end) {
  const std::vector<std::uint8_t> ones(size_t(std::max<std::int64_t>(0, end - begin)), 1);
  write_slab(path_, done_, H5T_NATIVE_UINT8, begin, end - begin, 0, ones.data());
}

void SamplesFile::clear_done(std::int64_t begin, std::int64_t end) {
  const std::vector<std::uint8_t> zeros(size_t(std::max<std::int64_t>(0, end - begin)), 0);
  write_slab(path_, done_, H5T_NATIVE_UINT8, begin, end - begin, 0, zeros.data());
}

void SamplesFile::read_rows(std::int64_t begin, std::int64_t n, SampleRows& r, bool ve) const {
  if (begin < 0 || n < 0 || begin + n > info_.rows) throw InvalidArgument(path_ + ": rows out of range");
  r.resize(n, info_.latent_dim, info_.z0);
  read_slab(path_, zall_, H5T_NATIVE_FLOAT, begin, n, info_.latent_dim, r.zall.data());
  read_slab(path_, domain_, H5T_NATIVE_FLOAT, begin, n, info_.z0, r.domain_energy.data());
  read_slab(path_, energy_, H5T_NATIVE_DOUBLE, begin, n, 0, r.energy.data());
  read_slab(path_, pairs_, H5T_NATIVE_INT, begin, n, 0, r.pairs.data());
  read_slab(path_, colliding_, H5T_NATIVE_UINT8, begin, n, 0, r.colliding.data());
  r.clearance.resize(info_.clearance_points > 0 ? n : 0);
  read_slab(path_, clearance_, H5T_NATIVE_FLOAT, begin, r.clearance.size(), 0, r.clearance.data());
  const int C = info_.contact_regions > 0 ? contact_row_bytes(info_.contact_regions) : 0;
  r.contacts.resize(C > 0 ? n : 0, C);
  read_slab(path_, contacts_, H5T_NATIVE_UINT8, begin, r.contacts.rows(), C, r.contacts.data());
  const std::int64_t nv = ve ? std::clamp<std::int64_t>(vertex_energy_rows() - begin, 0, n) : 0;
  r.vertex_energy.resize(nv, info_.vertices);
  read_slab(path_, vertex_, H5T_NATIVE_FLOAT, begin, nv, info_.vertices, r.vertex_energy.data());
}

std::vector<std::uint8_t> SamplesFile::read_done() const {
  std::vector<std::uint8_t> d(size_t(info_.rows));
  read_slab(path_, done_, H5T_NATIVE_UINT8, 0, info_.rows, 0, d.data());
  return d;
}

void SamplesFile::flush() {
  if (H5Fflush(file_.get(), H5F_SCOPE_GLOBAL) < 0) fail_io(tmp_.empty() ? path_ : tmp_, "HDF5: flush failed");
}

void SamplesFile::commit() {
  zall_.reset(), domain_.reset(), energy_.reset(), pairs_.reset(), colliding_.reset();
  done_.reset(), vertex_.reset(), clearance_.reset(), contacts_.reset();
  if (file_.close() < 0) fail_io(path_, "HDF5: close failed");
  if (!tmp_.empty()) {
    std::error_code ec;
    fs::rename(tmp_, path_, ec);
    if (ec) fail_io(path_, "cannot rename " + tmp_ + ": " + ec.message());
    tmp_.clear();
  }
}

SamplesFile::~SamplesFile() {
  if (!tmp_.empty() && file_) {  // created but never committed: leave no half file behind
    zall_.reset(), domain_.reset(), energy_.reset(), pairs_.reset(), colliding_.reset();
    done_.reset(), vertex_.reset(), clearance_.reset(), contacts_.reset(), file_.reset();
    std::error_code ec;
    fs::remove(tmp_, ec);
  }
}

SamplesInfo expected_info(const AugmentOptions& o, int latent_dim, int z0, int vertices,
                          const std::string& fingerprint) {
  if (o.samples <= 0) throw InvalidArgument("--samples must be positive");
  if (o.shard_count <= 0 || o.shard_index < 0 || o.shard_index >= o.shard_count)
    throw InvalidArgument("--shard " + std::to_string(o.shard_index) + "/" +
                          std::to_string(o.shard_count) + ": expected i/n with 0 <= i < n");
  if (o.block <= 0) throw InvalidArgument("--block must be positive");
  if (o.vertex_energy < 0 || o.vertex_energy > o.samples)
    throw InvalidArgument("--vertex-energy " + std::to_string(o.vertex_energy) +
                          ": expected 0.." + std::to_string(o.samples));
  SamplesInfo in;
  in.seed = o.seed;
  in.total = o.samples;
  // floor(i M / n) without overflow for any M below 2^63 / n.
  auto cut = [&](std::int64_t i) {
    const std::int64_t M = o.samples, n = o.shard_count;
    return (M / n) * i + (M % n) * i / n;
  };
  in.first = cut(o.shard_index);
  in.rows = cut(o.shard_index + 1) - in.first;
  if (in.rows == 0)
    throw InvalidArgument("shard " + std::to_string(o.shard_index) + "/" +
                          std::to_string(o.shard_count) + " of " + std::to_string(o.samples) +
                          " samples is empty");
  in.latent_dim = latent_dim;
  in.z0 = z0;
  in.vertices = vertices;
  in.model_fingerprint = fingerprint;
  in.vertex_energy_samples = o.vertex_energy;
  if (o.clearance_points < 0) throw InvalidArgument("clearance: points must be >= 0 (0: no clearance)");
  if (o.clearance_points > 0) {
    check_clearance_options({o.clearance_points, o.clearance_exclusion}, "augment");
    in.clearance_points = o.clearance_points;
    in.clearance_exclusion = o.clearance_exclusion;
  }
  if (o.contact_regions != 0) {
    check_contact_regions(o.contact_regions, vertices, "augment");
    in.contact_regions = o.contact_regions;
  }
  return in;
}

std::string attribute_difference(const SamplesInfo& a, const SamplesInfo& b, bool ignore_first) {
  auto d = [](const char* what, auto x, auto y) {
    std::string s = std::string(what) + " ";
    if constexpr (std::is_same_v<decltype(x), std::string>) s += x + " vs " + y;
    else s += std::to_string(x) + " vs " + std::to_string(y);
    return s;
  };
  if (a.model_fingerprint != b.model_fingerprint)
    return d("model_fingerprint", a.model_fingerprint, b.model_fingerprint);
  if (a.source != b.source) return d("source", a.source, b.source);
  if (a.seed != b.seed) return d("seed", a.seed, b.seed);
  if (a.total != b.total) return d("total", a.total, b.total);
  if (!ignore_first && a.first != b.first) return d("first", a.first, b.first);
  if (!ignore_first && a.rows != b.rows) return d("rows", a.rows, b.rows);
  if (a.latent_dim != b.latent_dim) return d("latent_dim", a.latent_dim, b.latent_dim);
  if (a.z0 != b.z0) return d("z0", a.z0, b.z0);
  if (a.vertices != b.vertices) return d("vertices", a.vertices, b.vertices);
  if (a.vertex_energy_samples != b.vertex_energy_samples)
    return d("vertex_energy_samples", a.vertex_energy_samples, b.vertex_energy_samples);
  if (a.clearance_points != b.clearance_points)
    return d("clearance_points", a.clearance_points, b.clearance_points);
  if (a.clearance_exclusion != b.clearance_exclusion)
    return d("clearance_exclusion", a.clearance_exclusion, b.clearance_exclusion);
  if (a.contact_regions != b.contact_regions) return d("contact_regions", a.contact_regions, b.contact_regions);
  return "";
}

void check_contact_regions(int regions, int vertices, const std::string& context) {
  if (regions < 1 || regions > std::min(vertices, kMaxContactRegions))
    throw InvalidArgument(context + ": contact types need 1 <= regions <= " +
                          std::to_string(std::min(vertices, kMaxContactRegions)) +
                          " (the reference's vertices), got " + std::to_string(regions));
}

SamplesInfo read_samples_info(const std::string& path) { return SamplesFile::open(path, false).info(); }


LabelledSamples read_samples(const std::string& path) {
  const SamplesFile f = SamplesFile::open(path, false);
  const SamplesInfo& in = f.info();
  const bool codes = in.source == kCodesSource;
  if (in.first_missing >= 0 && !codes)
    throw ParseError(path, 0, "row " + std::to_string(in.first_missing) + " (sample " +
                                  std::to_string(in.first + in.first_missing) + ") is not done; " +
                                  std::to_string(in.done) + " of " + std::to_string(in.rows) +
                                  " rows are (rerun augment with the same arguments to finish)");
  SampleRows r;
  f.read_rows(0, codes && in.first_missing >= 0 ? in.first_missing : in.rows, r, false);
  LabelledSamples s;
  s.zall = std::move(r.zall);
  s.domain_energy = std::move(r.domain_energy);
  s.energy = std::move(r.energy);
  s.pairs = std::move(r.pairs);
  s.colliding = Eigen::Map<const Eigen::Matrix<std::uint8_t, Eigen::Dynamic, 1>>(
      r.colliding.data(), Eigen::Index(r.colliding.size()));
  s.clearance = std::move(r.clearance);
  s.contact_regions = in.contact_regions;
  s.contacts = std::move(r.contacts);
  return s;
}

void merge_samples(const std::vector<std::string>& shards, const std::string& out) {
  if (shards.empty()) throw InvalidArgument("merge: no shards given");
  std::vector<SamplesFile> files;
  for (const std::string& p : shards) {
    if (fs::exists(out) && fs::equivalent(p, out))
      throw InvalidArgument("merge: output " + out + " is one of the shards");
    files.push_back(SamplesFile::open(p, false));
    const SamplesInfo& in = files.back().info();
    if (in.source != "uniform")
      throw InvalidArgument(p + ": holds arbitrary codes (source \"" + in.source +
                            "\"), not a shard of an augment run");
    if (in.first_missing >= 0)
      throw InvalidArgument(p + ": incomplete shard, row " + std::to_string(in.first_missing) +
                            " (sample " + std::to_string(in.first + in.first_missing) +
                            ") is not done (rerun its augment to finish it)");
    const std::string diff = attribute_difference(files.front().info(), in, true);
    if (!diff.empty())
      throw InvalidArgument(p + ": not a shard of the same run as " + shards.front() + " (" + diff + ")");
  }
  std::vector<size_t> order(files.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return files[a].info().first < files[b].info().first; });
  std::int64_t at = 0;
  for (size_t k : order) {
    const SamplesInfo& in = files[k].info();
    if (in.first > at)
      throw InvalidArgument("merge: samples [" + std::to_string(at) + ", " + std::to_string(in.first) +
                            ") are in no shard");
    if (in.first < at)
      throw InvalidArgument("merge: " + shards[k] + " (samples [" + std::to_string(in.first) + ", " +
                            std::to_string(in.first + in.rows) + ")) overlaps samples before " +
                            std::to_string(at));
    at = in.first + in.rows;
  }
  const std::int64_t total = files.front().info().total;
  if (at != total)
    throw InvalidArgument("merge: samples [" + std::to_string(at) + ", " + std::to_string(total) +
                          ") are in no shard");
  SamplesInfo whole = files.front().info();
  whole.first = 0;
  whole.rows = total;
  SamplesFile o = SamplesFile::create(out, whole);
  constexpr std::int64_t kBlock = 2048;  // rows per copy (vertex_energy rows are #V floats)
  SampleRows rows;
  for (size_t k : order) {
    const SamplesFile& f = files[k];
    for (std::int64_t b = 0; b < f.info().rows; b += kBlock) {
      const std::int64_t n = std::min(kBlock, f.info().rows - b);
      f.read_rows(b, n, rows, true);
      o.write_rows(f.info().first + b, rows);
      o.mark_done(f.info().first + b, f.info().first + b + n);
    }
  }
  o.commit();
}

}  // namespace lcol
