// _lcollision: the compiled part of the Python package `lcollision` (pybind11).
//
// Arrays cross the boundary as NumPy arrays (no libtorch headers here: the PyTorch side,
// collision_probability as a torch.autograd.Function, is pure Python in lcollision/).
// Conventions, checked on every call (ValueError naming the argument otherwise):
//   vertices: float64, C-contiguous, [#V, 3] or a batch [B, #V, 3], finite;
//   faces:    integer (any width), C-contiguous, [F, 3], indices in [0, #V);
//   z:        float32 or float64 (converted to float32), C-contiguous, [L] or [B, L], finite.
// lcol exceptions: InvalidArgument, TopologyError, ParseError -> ValueError; IoError -> OSError;
// other lcol::Error -> RuntimeError (the message is kept). Long calls release the GIL.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>
#include <tbb/parallel_for.h>

#include <time.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "collision/self_collision.h"
#include "mesh/errors.h"
#include "mesh/family.h"
#include "mesh/io.h"
#include "nn/cascade.h"
#include "nn/detector.h"
#include "nn/fingerprint.h"
#include "nn/pose_space.h"
#include "response/exact.h"
#include "response/keep_detail.h"
#include "response/resolve.h"
#include "response/sequence.h"

namespace py = pybind11;
using namespace lcol;

namespace {

[[noreturn]] void bad(const std::string& arg, const std::string& what) {
  throw py::value_error(arg + ": " + what);
}

// A path from Python may hold a NUL byte, which the file system would read as its end (the
// message then named a shorter path): refused, naming the argument.
const std::string& path_arg(const std::string& path, const std::string& arg) {
  if (path.find('\0') != std::string::npos) bad(arg, "contains a NUL byte");
  return path;
}

std::string shape_str(const py::array& a) {
  std::string s = "[";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + "]";
}

py::array as_array(const py::handle& h, const std::string& arg) {
  if (!py::isinstance<py::array>(h))
    bad(arg, std::string("expected a numpy array, got ") + std::string(py::str(h.get_type().attr("__name__"))));
  return py::reinterpret_borrow<py::array>(h);
}

void require_contiguous(const py::array& a, const std::string& arg) {
  if (!(a.flags() & py::array::c_style))
    bad(arg, "must be C-contiguous (use numpy.ascontiguousarray)");
}

// vertices [#V, 3] (batch = false) or [B, #V, 3] (batch = true): float64, contiguous, finite.
// Returns the poses (copies).
std::vector<Vertices> vertices_from(const py::array& a, const std::string& arg, bool& batch,
                                    Eigen::Index expected_rows = -1) {
  if (!a.dtype().is(py::dtype::of<double>()))
    bad(arg, "dtype must be float64, got " + std::string(py::str(a.dtype())));
  if (a.ndim() != 2 && a.ndim() != 3)
    bad(arg, "shape must be [#V, 3] or [B, #V, 3], got " + shape_str(a));
  batch = a.ndim() == 3;
  const py::ssize_t B = batch ? a.shape(0) : 1;
  const py::ssize_t n = a.shape(a.ndim() - 2), c = a.shape(a.ndim() - 1);
  if (c != 3) bad(arg, "shape must be [#V, 3] or [B, #V, 3], got " + shape_str(a));
  if (expected_rows >= 0 && n != expected_rows)
    bad(arg, "has " + std::to_string(n) + " vertices, expected " + std::to_string(expected_rows) +
                 " (the topology's)");
  require_contiguous(a, arg);
  const double* p = static_cast<const double*>(a.data());
  std::vector<Vertices> out(size_t(B), Vertices(n, 3));
  for (py::ssize_t b = 0; b < B; ++b) {
    const double* src = p + b * n * 3;
    for (py::ssize_t k = 0; k < n * 3; ++k)
      if (!std::isfinite(src[k])) {
        const py::ssize_t v = k / 3;
        bad(arg, "non-finite coordinate " + std::to_string(src[k]) + " at " +
                     (batch ? "pose " + std::to_string(b) + ", " : std::string()) + "vertex " +
                     std::to_string(v));
      }
    std::memcpy(out[size_t(b)].data(), src, sizeof(double) * size_t(n * 3));
  }
  return out;
}

Faces faces_from(const py::handle& h, const std::string& arg) {
  const py::array a = as_array(h, arg);
  if (a.dtype().kind() != 'i' && a.dtype().kind() != 'u')
    bad(arg, "dtype must be an integer type, got " + std::string(py::str(a.dtype())));
  if (a.ndim() != 2 || a.shape(1) != 3) bad(arg, "shape must be [F, 3], got " + shape_str(a));
  if (a.shape(0) == 0) bad(arg, "has no faces");
  require_contiguous(a, arg);
  if (a.dtype().kind() == 'u' && a.dtype().itemsize() == 8) {
    // uint64 beyond INT64_MAX would wrap to a negative int64 below: name the value as given.
    const auto au = py::array_t<std::uint64_t, py::array::c_style>::ensure(a);
    for (py::ssize_t k = 0; k < a.shape(0) * 3; ++k)
      if (au.data()[k] > std::uint64_t(std::numeric_limits<int>::max()))
        bad(arg, "index " + std::to_string(au.data()[k]) + " of face " + std::to_string(k / 3) + " out of range");
  }
  const auto ai = py::array_t<std::int64_t, py::array::c_style | py::array::forcecast>::ensure(a);
  const std::int64_t* p = ai.data();
  Faces F(a.shape(0), 3);
  for (py::ssize_t k = 0; k < a.shape(0) * 3; ++k) {
    if (p[k] < 0 || p[k] > std::numeric_limits<int>::max())
      bad(arg, "index " + std::to_string(p[k]) + " of face " + std::to_string(k / 3) + " out of range");
    F.data()[k] = int(p[k]);
  }
  return F;
}

// z [L] or [B, L] -> B x L float32 (batch tells which).
MatrixXfR codes_from(const py::handle& h, const std::string& arg, int L, bool& batch) {
  const py::array a = as_array(h, arg);
  if (a.dtype().kind() != 'f')
    bad(arg, "dtype must be float32 or float64, got " + std::string(py::str(a.dtype())));
  if (a.ndim() != 1 && a.ndim() != 2)
    bad(arg, "shape must be [L] or [B, L] with L = " + std::to_string(L) + ", got " + shape_str(a));
  batch = a.ndim() == 2;
  if (a.shape(a.ndim() - 1) != L)
    bad(arg, "has " + std::to_string(a.shape(a.ndim() - 1)) + " coordinates, expected the latent size " +
                 std::to_string(L));
  require_contiguous(a, arg);
  const auto af = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(a);
  const py::ssize_t B = batch ? a.shape(0) : 1;
  MatrixXfR Z(B, L);
  std::memcpy(Z.data(), af.data(), sizeof(float) * size_t(B * L));
  for (Eigen::Index k = 0; k < Z.size(); ++k)
    if (!std::isfinite(Z.data()[k]))
      bad(arg, "not a finite float32 value (NaN, inf, or beyond the float32 range of codes) at " +
                   (batch ? "row " + std::to_string(k / L) + ", " : std::string()) + "coordinate " +
                   std::to_string(k % L));
  return Z;
}

py::array_t<double> vertices_to_numpy(const Vertices& V) {
  py::array_t<double> a({py::ssize_t(V.rows()), py::ssize_t(3)});
  std::memcpy(a.mutable_data(), V.data(), sizeof(double) * size_t(V.size()));
  return a;
}

py::array_t<double> vertices_to_numpy(const std::vector<Vertices>& Vs, Eigen::Index n) {
  py::array_t<double> a({py::ssize_t(Vs.size()), py::ssize_t(n), py::ssize_t(3)});
  double* p = a.mutable_data();
  for (const Vertices& V : Vs) {
    std::memcpy(p, V.data(), sizeof(double) * size_t(V.size()));
    p += V.size();
  }
  return a;
}

py::array_t<float> floats_to_numpy(const float* p, py::ssize_t rows, py::ssize_t cols, bool batch) {
  py::array_t<float> a = batch ? py::array_t<float>({rows, cols}) : py::array_t<float>({cols});
  std::memcpy(a.mutable_data(), p, sizeof(float) * size_t(rows * cols));
  return a;
}

py::array_t<std::int64_t> pairs_to_numpy(const std::vector<std::array<int, 2>>& pairs) {
  py::array_t<std::int64_t> a({py::ssize_t(pairs.size()), py::ssize_t(2)});
  std::int64_t* p = a.mutable_data();
  for (size_t i = 0; i < pairs.size(); ++i) {
    p[2 * i] = pairs[i][0];
    p[2 * i + 1] = pairs[i][1];
  }
  return a;
}

// The result as Python sees it (arrays owned by NumPy).
struct PyResult {
  py::array_t<std::int64_t> pairs;      // [P, 2] face indices, a < b, sorted
  py::array_t<double> depths;           // [P]
  py::array_t<double> vertex_energy;    // [#V]
  double energy = 0;
  py::array_t<std::int64_t> adjacent_pairs;  // [A, 2] (only with adjacent=True; else [0, 2])
};

PyResult to_py(const CollisionResult& r, Eigen::Index nv) {
  PyResult o;
  o.pairs = pairs_to_numpy(r.pairs);
  o.depths = py::array_t<double>(py::ssize_t(r.depths.size()));
  if (!r.depths.empty()) std::memcpy(o.depths.mutable_data(), r.depths.data(), sizeof(double) * r.depths.size());
  o.vertex_energy = py::array_t<double>(py::ssize_t(nv));
  if (r.vertex_energy.size() == nv)
    std::memcpy(o.vertex_energy.mutable_data(), r.vertex_energy.data(), sizeof(double) * size_t(nv));
  else
    std::fill(o.vertex_energy.mutable_data(), o.vertex_energy.mutable_data() + nv, 0.0);
  o.energy = r.energy;
  o.adjacent_pairs = pairs_to_numpy(r.adjacent_pairs);
  return o;
}

// --- exact detector ---------------------------------------------------------------------

struct PyDetector {
  Faces F;
  std::shared_ptr<const SelfCollisionDetector> det;  // null until the first pose without a reference
  Eigen::Index nv = -1;                               // -1: not known yet
  std::mutex build;

  // The detector, built on `first` (the first pose checked) when no reference was given.
  // Results do not depend on the reference (it only shapes the hierarchy).
  const SelfCollisionDetector& get(const Vertices& first) {
    std::lock_guard<std::mutex> lock(build);
    if (!det) {
      det = std::make_shared<const SelfCollisionDetector>(F, first);
      nv = first.rows();
    }
    return *det;
  }
};

void check_faces_fit(const Faces& F, Eigen::Index nv, const std::string& arg) {
  const int max_index = F.maxCoeff();
  if (max_index >= nv)
    bad("faces", "index " + std::to_string(max_index) + " out of range for " + arg + " with " +
                     std::to_string(nv) + " vertices");
}

std::shared_ptr<PyDetector> make_detector(const py::handle& faces, const py::object& reference) {
  auto d = std::make_shared<PyDetector>();
  d->F = faces_from(faces, "faces");
  if (reference.is_none()) return d;
  bool batch = false;
  const std::vector<Vertices> ref = vertices_from(as_array(reference, "reference"), "reference", batch);
  if (batch) bad("reference", "must be one pose [#V, 3], got a batch");
  check_faces_fit(d->F, ref[0].rows(), "a reference");
  py::gil_scoped_release nogil;
  d->get(ref[0]);
  return d;
}

// Validated poses for detector d (fixes the topology's vertex count on first use). An empty
// batch [0, #V, 3] is returned as it is when allow_empty (check and collides answer it with
// an empty result, as decode gives it), else refused.
std::vector<Vertices> poses_for(PyDetector& d, const py::handle& vertices, bool& batch, bool allow_empty = false) {
  std::vector<Vertices> poses = vertices_from(as_array(vertices, "vertices"), "vertices", batch, d.nv);
  if (poses.empty()) {
    if (!allow_empty) bad("vertices", "empty batch [0, #V, 3]");
    return poses;
  }
  if (d.nv < 0) check_faces_fit(d.F, poses[0].rows(), "vertices");
  return poses;
}

py::object check(PyDetector& d, const py::handle& vertices, bool adjacent) {
  bool batch = false;
  const std::vector<Vertices> poses = poses_for(d, vertices, batch, true);
  if (poses.empty()) return py::list();
  CollisionRequest req;
  req.adjacent = adjacent;
  std::vector<CollisionResult> rs;
  {
    py::gil_scoped_release nogil;
    const SelfCollisionDetector& det = d.get(poses[0]);
    if (batch)
      rs = det.detect_many(poses, req);
    else
      rs.push_back(det.detect(poses[0], req));
  }
  if (!batch) return py::cast(to_py(rs[0], d.nv));
  py::list out;
  for (const auto& r : rs) out.append(py::cast(to_py(r, d.nv)));
  return std::move(out);
}

py::object collides(PyDetector& d, const py::handle& vertices) {
  bool batch = false;
  const std::vector<Vertices> poses = poses_for(d, vertices, batch, true);
  if (poses.empty()) return py::array_t<bool>(py::ssize_t(0));
  std::vector<char> hit(poses.size(), 0);
  {
    py::gil_scoped_release nogil;
    const SelfCollisionDetector& det = d.get(poses[0]);
    if (batch)
      tbb::parallel_for(size_t(0), poses.size(), [&](size_t i) { hit[i] = det.collides(poses[i]); });
    else
      hit[0] = det.collides(poses[0]);
  }
  if (!batch) return py::bool_(hit[0] != 0);
  py::array_t<bool> a(py::ssize_t(hit.size()));
  for (size_t i = 0; i < hit.size(); ++i) a.mutable_data()[i] = hit[i] != 0;
  return std::move(a);
}

// For bench/bench_python.py: the same detections timed inside C++ (no Python, no array
// conversion). Returns the seconds of `repeats` passes over the batch: detect() pose after
// pose (parallel = False) or detect_many (parallel = True), by clock "wall" (steady_clock),
// "thread" (CPU time of the calling thread: immune to preemption on a loaded machine) or
// "process" (CPU time of all threads, for the parallel batch).
double time_detect(PyDetector& d, const py::handle& vertices, int repeats, bool parallel,
                   const std::string& clock) {
  bool batch = false;
  const std::vector<Vertices> poses = poses_for(d, vertices, batch);
  if (repeats < 1) bad("repeats", "must be >= 1");
  clockid_t id = CLOCK_MONOTONIC;
  if (clock == "thread")
    id = CLOCK_THREAD_CPUTIME_ID;
  else if (clock == "process")
    id = CLOCK_PROCESS_CPUTIME_ID;
  else if (clock != "wall")
    bad("clock", "must be \"wall\", \"thread\" or \"process\", got \"" + clock + "\"");
  auto now = [id] {
    timespec ts;
    clock_gettime(id, &ts);
    return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
  };
  py::gil_scoped_release nogil;
  const SelfCollisionDetector& det = d.get(poses[0]);
  volatile double sink = 0;
  const double t0 = now();
  for (int r = 0; r < repeats; ++r) {
    if (parallel) {
      for (const auto& res : det.detect_many(poses)) sink = sink + res.energy;
    } else {
      for (const Vertices& V : poses) sink = sink + det.detect(V).energy;
    }
  }
  return now() - t0;
}

// --- learned side -----------------------------------------------------------------------

struct PyPoseSpace {
  std::shared_ptr<const PoseSpace> space;
  std::string model_dir;
  ModelFingerprint fingerprint;  // of model_dir when it was loaded
  mutable std::once_flag exact_once;
  mutable std::shared_ptr<const SelfCollisionDetector> exact;
  const SelfCollisionDetector& exact_detector() const {
    std::call_once(exact_once, [this] { exact = make_exact_detector(space->faces(), space->reference()); });
    return *exact;
  }
};

struct PyNet {
  std::shared_ptr<const CollisionDetectorNet> net;
  std::string path;
};

py::array_t<std::int64_t> faces_to_numpy(const Faces& F) {
  py::array_t<std::int64_t> a({py::ssize_t(F.rows()), py::ssize_t(3)});
  for (Eigen::Index k = 0; k < F.size(); ++k) a.mutable_data()[k] = F.data()[k];
  return a;
}

py::object decode(const PyPoseSpace& s, const py::handle& z) {
  bool batch = false;
  const MatrixXfR Z = codes_from(z, "z", s.space->latent_dim(), batch);
  std::vector<Vertices> meshes;
  {
    py::gil_scoped_release nogil;
    meshes = s.space->decode(Z);
  }
  if (!batch) return vertices_to_numpy(meshes[0]);
  return vertices_to_numpy(meshes, s.space->reference().rows());
}

py::object encode(const PyPoseSpace& s, const py::handle& vertices) {
  bool batch = false;
  const std::vector<Vertices> poses =
      vertices_from(as_array(vertices, "vertices"), "vertices", batch, s.space->reference().rows());
  MatrixXfR Z(0, s.space->latent_dim());  // an empty batch encodes to [0, L], as decode gives [0, #V, 3]
  if (!poses.empty()) {
    py::gil_scoped_release nogil;
    Z = s.space->encode(poses);
  }
  return floats_to_numpy(Z.data(), Z.rows(), Z.cols(), batch);
}

// (values [B] or scalar, gradients [B, L] or [L]) of f = logit or probability.
py::tuple value_and_gradient(const PyNet& n, const py::handle& z, bool logit) {
  bool batch = false;
  const int L = n.net->latent_dim();
  const MatrixXfR Z = codes_from(z, "z", L, batch);
  MatrixXfR G(Z.rows(), L);
  std::vector<double> v(size_t(Z.rows()));
  {
    py::gil_scoped_release nogil;
    auto one = [&](Eigen::Index i) {
      v[size_t(i)] = logit ? n.net->logit_and_gradient(Z.row(i).data(), G.row(i).data())
                           : n.net->probability_and_gradient(Z.row(i).data(), G.row(i).data());
    };
    if (Z.rows() == 1)
      one(0);
    else  // const and thread-safe (autograd::grad leaves the parameters alone)
      tbb::parallel_for(Eigen::Index(0), Z.rows(), one);
  }
  py::object values;
  if (batch) {
    py::array_t<double> a(py::ssize_t(v.size()));
    std::memcpy(a.mutable_data(), v.data(), sizeof(double) * v.size());
    values = std::move(a);
  } else {
    values = py::float_(v[0]);
  }
  return py::make_tuple(values, floats_to_numpy(G.data(), G.rows(), L, batch));
}

py::object probability(const PyNet& n, const py::handle& z) {
  bool batch = false;
  const MatrixXfR Z = codes_from(z, "z", n.net->latent_dim(), batch);
  Eigen::VectorXf p;
  {
    py::gil_scoped_release nogil;
    p = n.net->probabilities(Z);
  }
  if (!batch) return py::float_(p[0]);
  py::array_t<float> a(py::ssize_t(p.size()));
  std::memcpy(a.mutable_data(), p.data(), sizeof(float) * size_t(p.size()));
  return std::move(a);
}

// The network with an exact fallback in [lo, hi) (nn/cascade.h); keeps its space and
// detector alive.
struct PyCascade {
  std::shared_ptr<const PoseSpace> space;
  std::shared_ptr<const CollisionDetectorNet> net;
  std::unique_ptr<CascadeDetector> cascade;
};

py::dict cascade_detect(const PyCascade& c, const py::handle& z) {
  bool batch = false;
  const MatrixXfR Z = codes_from(z, "z", c.space->latent_dim(), batch);
  CascadeResult r;
  {
    py::gil_scoped_release nogil;
    r = c.cascade->detect(Z);
  }
  const py::ssize_t M = py::ssize_t(r.probability.size());
  py::array_t<bool> hit(M), deferred(M);
  py::array_t<float> p(M);
  for (py::ssize_t i = 0; i < M; ++i) {
    hit.mutable_data()[i] = r.colliding[i] != 0;
    deferred.mutable_data()[i] = r.deferred[i] != 0;
    p.mutable_data()[i] = r.probability[i];
  }
  py::dict d;
  d["colliding"] = std::move(hit);
  d["deferred"] = std::move(deferred);
  d["probability"] = std::move(p);
  d["deferred_count"] = r.deferred_count;
  d["network_seconds"] = r.network_seconds;
  d["exact_seconds"] = r.exact_seconds;
  return d;
}

// An optional anchor argument: None -> an empty matrix, else one code [L] (1 x L).
MatrixXfR optional_code(const py::handle& anchor, const PyPoseSpace& s) {
  if (anchor.is_none()) return {};
  bool batch = false;
  MatrixXfR A = codes_from(anchor, "anchor", s.space->latent_dim(), batch);
  if (batch) bad("anchor", "takes one code [L]");
  return A;
}

ResolveResult run_resolve(const PyPoseSpace& s, const PyNet& n, const py::handle& z,
                          const ResolveOptions& o, const py::handle& anchor) {
  bool batch = false;
  const MatrixXfR Z = codes_from(z, "z", s.space->latent_dim(), batch);
  if (batch) bad("z", "resolve takes one code [L]; loop over a batch");
  if (n.net->latent_dim() != s.space->latent_dim())
    bad("detector", "latent size " + std::to_string(n.net->latent_dim()) +
                        " differs from the pose space's " + std::to_string(s.space->latent_dim()));
  const MatrixXfR A = optional_code(anchor, s);
  py::gil_scoped_release nogil;
  const Resolver resolver(*s.space, *n.net, s.exact_detector(), o);
  return resolver.solve(Z.data(), nullptr, A.size() > 0 ? A.data() : nullptr);
}


// resolve --input --keep-detail for Python (response/keep_detail.h: resolve_keeping_detail,
// with the CLI's default options): the input moved by the response's displacement, in the
// input's frame, as the CLI answers it.
py::dict keep_detail(const PyPoseSpace& s, const PyNet& n, const py::handle& vertices, int max_rechecks,
                     const py::handle& anchor) {
  bool batch = false;
  const Eigen::Index nv = s.space->reference().rows();
  const std::vector<Vertices> in = vertices_from(as_array(vertices, "vertices"), "vertices", batch, nv);
  if (batch) bad("vertices", "keep_input_detail takes one mesh [#V, 3]; loop over a batch");
  if (max_rechecks < 0) bad("max_rechecks", "must be >= 0");
  if (n.net->latent_dim() != s.space->latent_dim())
    bad("detector", "latent size " + std::to_string(n.net->latent_dim()) +
                        " differs from the pose space's " + std::to_string(s.space->latent_dim()));
  const Vertices& input = in[0];
  const MatrixXfR A = optional_code(anchor, s);
  py::dict d;
  InputResponse ir;
  {
    py::gil_scoped_release nogil;
    const SelfCollisionDetector& exact = s.exact_detector();
    const ExactCheck input_check = exact_check(exact, input);
    const MatrixXfR Z = s.space->encode({input});
    if (!input_check.colliding) {  // a free input is its own answer; z its code, as the CLI's chain
      ir.mesh = input, ir.certified = true, ir.detail = 1, ir.check = input_check;
      ir.result.solver_status = ir.solver_status = "free_start";
      ir.result.Z = Z.row(0).transpose();
    } else {
      const Resolver resolver(*s.space, *n.net, exact);
      ir = resolve_keeping_detail(resolver, *s.space, exact, input, Z.data(), max_rechecks,
                                  A.size() > 0 ? A.data() : nullptr);
    }
  }
  d["mesh"] = vertices_to_numpy(ir.mesh);
  d["certified"] = ir.certified;
  d["detail"] = ir.detail;
  d["by_residual"] = ir.by_residual;
  d["frame"] = ir.placed ? "input" : "reference";
  d["pairs"] = ir.certified ? ir.check.pairs : -1;
  d["energy"] = ir.certified ? ir.check.energy : -1.0;
  d["exact_checks"] = ir.exact_checks;
  d["solver_status"] = ir.solver_status;  // as the CLI's, free_decode included
  d["z"] = floats_to_numpy(ir.result.Z.data(), 1, ir.result.Z.size(), false);
  return d;
}

// resolve --sequence --smooth for Python (response/sequence.h: smooth_corrections).
py::dict smooth(PyDetector& d, const py::handle& inputs, const py::handle& answers, const py::handle& certified,
                double sigma, int passes, int release_rechecks) {
  bool b1 = false, b2 = false;
  const std::vector<Vertices> in = poses_for(d, inputs, b1);
  if (!b1) bad("inputs", "takes the frames [T, #V, 3]");
  const std::vector<Vertices> out = vertices_from(as_array(answers, "answers"), "answers", b2, d.nv);
  if (!b2 || out.size() != in.size())
    bad("answers", "must be [T, #V, 3] with the inputs' T = " + std::to_string(in.size()) + ", got " +
                       shape_str(as_array(answers, "answers")));
  const py::array c = as_array(certified, "certified");
  if (!c.dtype().is(py::dtype::of<bool>()) || c.ndim() != 1 || size_t(c.shape(0)) != in.size())
    bad("certified", "must be a bool array [T] with T = " + std::to_string(in.size()) + ", got " +
                         std::string(py::str(c.dtype())) + " " + shape_str(c));
  std::vector<bool> free(in.size());
  const py::array_t<bool> cb = py::reinterpret_borrow<py::array_t<bool>>(c);
  for (size_t t = 0; t < in.size(); ++t) free[t] = cb.at(py::ssize_t(t));
  SmoothOptions o;
  o.sigma = sigma;
  o.passes = passes;
  o.release_rechecks = release_rechecks;
  SmoothedSequence r;
  {
    py::gil_scoped_release nogil;
    r = smooth_corrections(d.get(in[0]), in, out, free, o);
  }
  py::dict res;
  res["answers"] = vertices_to_numpy(r.answers, d.nv);
  py::array_t<bool> changed(py::ssize_t(r.changed.size()));
  py::array_t<int> checks(py::ssize_t(r.changed.size()));
  for (size_t t = 0; t < r.changed.size(); ++t)
    changed.mutable_data()[t] = r.changed[t] != 0, checks.mutable_data()[t] = r.exact_checks[t];
  res["changed"] = changed;
  res["exact_checks"] = checks;
  return res;
}

}  // namespace

PYBIND11_MODULE(_lcollision, m) {
  m.doc() = "lcollision: exact self-collision detection and the learned collision constraint";

  // lcol exceptions -> Python (message kept).
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const IoError& e) {
      PyErr_SetString(PyExc_OSError, e.what());
    } catch (const InvalidArgument& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const TopologyError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const ParseError& e) {
      PyErr_SetString(PyExc_ValueError, e.what());
    } catch (const Error& e) {
      PyErr_SetString(PyExc_RuntimeError, e.what());
    }
  });

  py::class_<PyResult>(m, "CollisionResult", "Self-collisions of one pose (SelfCollisionDetector.check).")
      .def_readonly("pairs", &PyResult::pairs, "[P, 2] int64: colliding face pairs (a < b, sorted)")
      .def_readonly("depths", &PyResult::depths, "[P] float64: penetration depth per pair (mesh units)")
      .def_readonly("vertex_energy", &PyResult::vertex_energy,
                    "[#V] float64: per-vertex energy PDe (Algorithm 1: PD^2/6 per pair and vertex)")
      .def_readonly("energy", &PyResult::energy, "total energy = sum of PD^2 = sum(vertex_energy)")
      .def_readonly("adjacent_pairs", &PyResult::adjacent_pairs,
                    "[A, 2] int64: fold-overs of faces sharing a vertex (only with adjacent=True)")
      .def_property_readonly("colliding", [](const PyResult& r) { return r.pairs.shape(0) > 0; })
      .def_property_readonly("num_pairs", [](const PyResult& r) { return r.pairs.shape(0); })
      .def("__repr__", [](const PyResult& r) {
        char buf[128];
        std::snprintf(buf, sizeof buf, "CollisionResult(colliding=%s, pairs=%lld, energy=%.6g)",
                      r.pairs.shape(0) ? "True" : "False", (long long)r.pairs.shape(0), r.energy);
        return std::string(buf);
      });

  py::class_<PyDetector, std::shared_ptr<PyDetector>>(m, "SelfCollisionDetector",
                         "Exact self-collision detector of one topology (built once, refitted per pose).")
      .def(py::init(&make_detector), py::arg("faces"), py::arg("reference") = py::none(),
           "faces: int [F, 3], 0-based; reference: optional float64 [#V, 3] pose shaping the "
           "hierarchy (default: the first pose checked; results do not depend on it)")
      .def("check", &check, py::arg("vertices"), py::kw_only(), py::arg("adjacent") = false,
           "vertices float64 [#V, 3] -> CollisionResult; [B, #V, 3] -> list of B results (in parallel)")
      .def("collides", &collides, py::arg("vertices"),
           "early-exit query: [#V, 3] -> bool; [B, #V, 3] -> bool array [B] (in parallel)")
      .def("_time_detect", &time_detect, py::arg("vertices"), py::arg("repeats") = 1,
           py::arg("parallel") = false, py::arg("clock") = "wall",
           "seconds of C++-side detect() over the batch (benchmarks); clock: wall | thread | process")
      .def_property_readonly("num_vertices", [](const PyDetector& d) -> py::object {
        if (d.nv < 0) return py::none();
        return py::int_(d.nv);
      }, "#V (None until the first pose when built without a reference)")
      .def_property_readonly("num_faces", [](const PyDetector& d) { return d.F.rows(); })
      .def("__repr__", [](const PyDetector& d) {
        return "SelfCollisionDetector(faces=" + std::to_string(d.F.rows()) + ", vertices=" +
               (d.nv < 0 ? std::string("None") : std::to_string(d.nv)) + ")";
      })
      .def_property_readonly("faces", [](const PyDetector& d) { return faces_to_numpy(d.F); });

  m.def("read_mesh", [](const std::string& path) {
        path_arg(path, "path");
        TriMesh t;
        {
          py::gil_scoped_release nogil;
          t = read_mesh(path);
        }
        return py::make_tuple(vertices_to_numpy(t.V), faces_to_numpy(t.F));
      }, py::arg("path"), "OBJ/PLY/OFF file -> (vertices float64 [#V, 3], faces int64 [F, 3])");
  m.def("load_family", [](const std::string& folder) {
        path_arg(folder, "folder");
        MeshFamily f;
        {
          py::gil_scoped_release nogil;
          f = load_family(folder);
        }
        return py::make_tuple(vertices_to_numpy(f.poses, f.num_vertices()), faces_to_numpy(f.F), f.files);
      }, py::arg("folder"),
      "folder of meshes of one topology (natural order) -> (poses float64 [N, #V, 3], faces [F, 3], files)");

  // A detector trained for another model is refused, as the CLI refuses it (detector_cli.h).
  const auto check_same_model = [](const PyPoseSpace& s, const PyNet& n) {
    const std::string& fp = n.net->model_fingerprint();
    if (!fp.empty() && !s.fingerprint.matches(fp))
      throw InvalidArgument(n.path + ": trained for another model (fingerprint " + fp + ", " + s.model_dir +
                            " has " + s.fingerprint.current + "; or that folder's files changed since)");
  };

  py::class_<PyPoseSpace, std::shared_ptr<PyPoseSpace>>(m, "PoseSpace",
                                                      "Learned pose space (stage 1 model folder).")
      .def(py::init([](const std::string& dir) {
             path_arg(dir, "model_dir");
             auto s = std::make_shared<PyPoseSpace>();
             {
               py::gil_scoped_release nogil;
               // The model and its fingerprint read together (a folder rewritten meanwhile is read again).
               s->space = std::make_shared<const PoseSpace>(PoseSpace::load(dir, s->fingerprint));
             }
             s->model_dir = dir;
             return s;
           }), py::arg("model_dir"))
      .def_property_readonly("latent_dim", [](const PyPoseSpace& s) { return s.space->latent_dim(); })
      .def_property_readonly("z0", [](const PyPoseSpace& s) { return s.space->embedding().z0(); })
      .def_property_readonly("num_vertices", [](const PyPoseSpace& s) { return s.space->reference().rows(); })
      .def_property_readonly("faces", [](const PyPoseSpace& s) { return faces_to_numpy(s.space->faces()); })
      .def_property_readonly("reference", [](const PyPoseSpace& s) { return vertices_to_numpy(s.space->reference()); })
      .def_property_readonly("model_dir", [](const PyPoseSpace& s) { return s.model_dir; })
      .def_property_readonly("box", [](const PyPoseSpace& s) {
        const LatentBox& b = s.space->box();
        return py::make_tuple(floats_to_numpy(b.lo.data(), 1, b.lo.size(), false),
                              floats_to_numpy(b.hi.data(), 1, b.hi.size(), false));
      }, "(lo, hi) float32 [L]: the latent sampling box")
      .def("sample_box", [](const PyPoseSpace& s, std::uint64_t seed, std::int64_t first, std::int64_t n) {
        if (n < 1) bad("n", "must be >= 1");
        if (first < 0) bad("first", "must be >= 0");
        const MatrixXfR Z = s.space->box().sample(seed, first, n);
        return floats_to_numpy(Z.data(), Z.rows(), Z.cols(), true);
      }, py::arg("seed"), py::arg("first"), py::arg("n"),
      "codes first..first+n-1 of the box sampler (the CLI's augment / resolve --random): float32 [n, L]")
      .def("decode", &decode, py::arg("z"), "z [L] or [B, L] -> vertices float64 [#V, 3] or [B, #V, 3]")
      .def("encode", &encode, py::arg("vertices"), "vertices [#V, 3] or [B, #V, 3] -> z float32 [L] or [B, L]")
      .def("exact_detector", [](const PyPoseSpace& s) {
        auto d = std::make_shared<PyDetector>();
        {
          py::gil_scoped_release nogil;
          s.exact_detector();
        }
        d->F = s.space->faces();
        d->det = s.exact;
        d->nv = s.space->reference().rows();
        return d;
      }, "the exact SelfCollisionDetector of this topology (built on the reference pose)");

  py::class_<PyNet>(m, "Detector", "Learned self-collision detector on latent codes (stage 2).")
      .def(py::init([](const std::string& path, int latent_dim, int z0) {
             if (latent_dim < 0) bad("latent_dim", "must be >= 0 (0: any), got " + std::to_string(latent_dim));
             if (z0 < 0) bad("z0", "must be >= 0 (0: any), got " + std::to_string(z0));
             path_arg(path, "path");
             PyNet n;
             {
               py::gil_scoped_release nogil;
               n.net = std::make_shared<const CollisionDetectorNet>(CollisionDetectorNet::load(path, latent_dim, z0));
             }
             n.path = path;
             return n;
           }), py::arg("path"), py::arg("latent_dim") = 0, py::arg("z0") = 0)
      .def_property_readonly("latent_dim", [](const PyNet& n) { return n.net->latent_dim(); })
      .def_property_readonly("z0", [](const PyNet& n) { return n.net->z0(); })
      .def_property_readonly("activation", [](const PyNet& n) { return to_string(n.net->activation()); })
      .def_property_readonly("variant", [](const PyNet& n) { return to_string(n.net->variant()); })
      .def_property_readonly("path", [](const PyNet& n) { return n.path; })
      .def("probability", &probability, py::arg("z"), "P(colliding): z [L] -> float, [B, L] -> float32 [B]")
      .def("probability_and_gradient",
           [](const PyNet& n, const py::handle& z) { return value_and_gradient(n, z, false); }, py::arg("z"),
           "(p, dp/dz): z [L] -> (float, float32 [L]); [B, L] -> (float64 [B], float32 [B, L])")
      .def("logit_and_gradient",
           [](const PyNet& n, const py::handle& z) { return value_and_gradient(n, z, true); }, py::arg("z"),
           "(logit, dlogit/dz), shapes as probability_and_gradient (the logit does not saturate)");
  m.def("set_threads", [](int n) {
          if (n < 1 || n > 1024) bad("n", "must be in 1..1024, got " + std::to_string(n));
          set_detector_threads(n);
        }, py::arg("n"),
        "libtorch threads of the learned detector (OpenBLAS stays at one); n > 1 wants "
        "OMP_WAIT_POLICY=PASSIVE in the environment before Python starts (libgomp reads it when "
        "it is loaded)");

  py::class_<PyCascade, std::shared_ptr<PyCascade>>(
      m, "Cascade",
      "The learned detector with an exact fallback: codes with lo <= P < hi are decoded and "
      "checked exactly, the rest answered by the network (P < lo: free, P >= hi: colliding). "
      "The band: evaluate's 'defer' lo/hi, or active --calibration's.")
      .def(py::init([check_same_model](const PyPoseSpace& s, const PyNet& n, double lo, double hi, int threads) {
             check_same_model(s, n);
             auto c = std::make_shared<PyCascade>();
             c->space = s.space;
             c->net = n.net;
             CascadeOptions o;
             o.lo = lo;
             o.hi = hi;
             o.threads = threads;
             py::gil_scoped_release nogil;
             c->cascade = std::make_unique<CascadeDetector>(*c->net, *c->space, o);
             return c;
           }), py::arg("space"), py::arg("detector"), py::arg("lo"), py::arg("hi"), py::kw_only(),
           py::arg("threads") = 1)
      .def_property_readonly("lo", [](const PyCascade& c) { return c.cascade->options().lo; })
      .def_property_readonly("hi", [](const PyCascade& c) { return c.cascade->options().hi; })
      .def("detect", &cascade_detect, py::arg("z"),
           "z [L] or [B, L] -> dict: colliding bool [B], deferred bool [B] (answered exactly), "
           "probability float32 [B], deferred_count, network_seconds, exact_seconds");

  py::class_<ResolveResult>(m, "ResolveResult", "Collision response of one code (lcollision.resolve).")
      .def_readonly("certified", &ResolveResult::certified, "decode(z) has no self-collision (exact detector)")
      .def_readonly("solver_success", &ResolveResult::solver_success)
      .def_readonly("classifier_success", &ResolveResult::classifier_success)
      .def_readonly("solver_status", &ResolveResult::solver_status)
      .def_readonly("iterations", &ResolveResult::iterations)
      .def_readonly("ms", &ResolveResult::milliseconds)
      .def_readonly("probability", &ResolveResult::constraint, "classifier(z) at the end")
      .def_readonly("threshold", &ResolveResult::threshold)
      .def_readonly("distance", &ResolveResult::distance, "||z - z*||")
      .def_readonly("rounds", &ResolveResult::rounds)
      .def_readonly("energy_before", &ResolveResult::energy_before)
      .def_readonly("energy_after", &ResolveResult::energy_after)
      .def_readonly("pairs_before", &ResolveResult::pairs_before)
      .def_readonly("pairs_after", &ResolveResult::pairs_after)
      .def_readonly("fallback", &ResolveResult::fallback, "certified by the exact fallback, not by a round")
      .def_readonly("exact_checks", &ResolveResult::exact_checks)
      .def_readonly("refine_t", &ResolveResult::refine_t, "z = z* + refine_t (z_found - z*) (1: not refined)")
      .def_readonly("fallback_domains", &ResolveResult::fallback_domains,
                    "domains whose latent blocks the fallback moved (0: no fallback)")
      .def_readonly("pushed", &ResolveResult::pushed,
                    "the fallback's answer is the push fallback's (nearer than the anchor's)")
      .def_readonly("given_anchor", &ResolveResult::given_anchor,
                    "the fallback headed for resolve's anchor argument (its mesh free)")
      .def_property_readonly("z", [](const ResolveResult& r) {
        return floats_to_numpy(r.Z.data(), 1, r.Z.size(), false);
      })
      .def_property_readonly("mesh_before", [](const ResolveResult& r) { return vertices_to_numpy(r.mesh_before); })
      .def_property_readonly("mesh_after", [](const ResolveResult& r) { return vertices_to_numpy(r.mesh_after); })
      .def("__repr__", [](const ResolveResult& r) {
        char buf[160];
        std::snprintf(buf, sizeof buf, "ResolveResult(certified=%s, iterations=%d, distance=%.6g, pairs %d -> %d)",
                      r.certified ? "True" : "False", r.iterations, r.distance, r.pairs_before, r.pairs_after);
        return std::string(buf);
      });

  m.def("_resolve", [check_same_model](const PyPoseSpace& s, const PyNet& n, const py::handle& z, double threshold,
                       double min_threshold, int max_rounds, int max_iterations, const std::string& algorithm,
                       bool keep_in_box, bool exact_fallback, bool exact_refine, bool local_fallback,
                       const std::string& metric, bool push_fallback, const py::object& anchor) {
        check_same_model(s, n);
        ResolveOptions o;
        o.threshold = threshold;
        o.min_threshold = min_threshold;
        o.max_rounds = max_rounds;
        o.max_iterations = max_iterations;
        o.algorithm = parse_resolve_algorithm(algorithm);
        o.keep_in_box = keep_in_box;
        o.exact_fallback = exact_fallback;
        o.exact_refine = exact_refine;
        o.local_fallback = local_fallback;
        o.push_fallback = push_fallback;
        o.metric = parse_resolve_metric(metric);
        return run_resolve(s, n, z, o, anchor);
      }, py::arg("space"), py::arg("detector"), py::arg("z"), py::arg("threshold") = 0.5,
      py::arg("min_threshold") = 0.05, py::arg("max_rounds") = 2, py::arg("max_iterations") = 200,
      py::arg("algorithm") = "slsqp", py::arg("keep_in_box") = true, py::arg("exact_fallback") = true,
      py::arg("exact_refine") = true, py::arg("local_fallback") = true, py::arg("metric") = "latent",
      py::arg("push_fallback") = true, py::arg("anchor") = py::none());
  m.def("smooth_corrections", &smooth, py::arg("detector"), py::arg("inputs"), py::arg("answers"),
        py::arg("certified"), py::arg("sigma") = 1.0, py::arg("passes") = 10, py::arg("release_rechecks") = 3,
        "The CLI's resolve --sequence --smooth SIGMA on an animation's frames: the corrections\n"
        "answers - inputs filtered over the frames with a Gaussian window of sigma frames, each frame's\n"
        "change kept only where detector (a SelfCollisionDetector) finds the answer free (the full\n"
        "change, else released around what collides in at most release_rechecks rounds, else 1/2,\n"
        "else 1/4), passes times. inputs, answers: float64 [T, #V, 3]; certified:\n"
        "bool [T], True where answers[t] is exactly free (a frame with False is left as it is).\n"
        "Returns a dict: answers float64 [T, #V, 3], changed bool [T], exact_checks int32 [T].");
  m.def("keep_input_detail", [check_same_model](const PyPoseSpace& s, const PyNet& n, const py::handle& v,
                                               int max_rechecks, const py::object& anchor) {
        check_same_model(s, n);
        return keep_detail(s, n, v, max_rechecks, anchor);
      }, py::arg("space"), py::arg("detector"), py::arg("vertices"), py::arg("max_rechecks") = 10,
        py::arg("anchor") = py::none(),
        "The CLI's resolve --input MESH --keep-detail (its default options; bit for bit after\n"
        "set_threads(1), the CLI's --threads 1): the mesh moved by the\n"
        "response's displacement, with its own detail. vertices: float64 [#V, 3]. A collision-free\n"
        "mesh is its own answer. Otherwise two responses of its code z* = space.encode(vertices) are\n"
        "tried and the one moving the mesh less is kept: the residual response (decode(z) + R certified,\n"
        "R = vertices - decode(z*): all the detail kept, by_residual) and the plain one with the detail\n"
        "released around what still collides (at most max_rechecks rounds). Returns a dict: mesh float64\n"
        "[#V, 3] in the input's frame, certified, detail (sum w|R| / sum |R|, 1 = all), by_residual,\n"
        "frame ('input'; 'reference' in the rare case the translation's rounding made the answer\n"
        "touch), pairs, energy (of mesh; -1 when not certified), exact_checks (as poses.json: the\n"
        "responses' and the answers', not the input's own check), solver_status, z. anchor (float [L],\n"
        "optional): both responses' fallback anchor when its mesh is free, as resolve(anchor=...);\n"
        "the previous frame's z for an animation (the CLI's --keep-detail --sequence).");
}
