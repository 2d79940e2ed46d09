// Frame-to-frame figures of an animation's collision response (`resolve --sequence`).
//
// Frame t has what went in, I_t, and the answer, A_t (#V x 3 double, one topology, mesh
// units); C_t = A_t - I_t is the response's correction (0 for a frame left as it was). With
// |.| the per-vertex Euclidean norm and means over the vertices:
//   correction_t   = mean_v |C_t|                             (t = 0 .. T-1)
//   jump_t         = mean_v |C_t - C_{t-1}|                   (t = 1 .. T-1)
//       how much the response itself moves the body between two frames, beyond the input's
//       own motion: 0 for a correction that stays put; a correction that switches on or off
//       between frames shows as its own size;
//   acceleration_t = mean_v |X_{t+1} - 2 X_t + X_{t-1}|       (t = 1 .. T-2, X = I or A)
//       the second difference: jitter the response adds shows as out > in.
// SequenceMotion takes the frames one at a time (memory: the last two frames) and keeps the
// per-frame figures.
//
// smooth_corrections (below) filters the corrections over the frames, keeping every answer
// that was exactly free exactly free.
#pragma once
#include <vector>

#include "collision/self_collision.h"
#include "mesh/mesh.h"

namespace lcol {

class SequenceMotion {
 public:
  // The next frame. Throws InvalidArgument when `in` and `out` differ in size from each other
  // or from the earlier frames'.
  void add(const Vertices& in, const Vertices& out);

  int frames() const { return frames_; }
  const std::vector<double>& corrections() const { return corrections_; }    // T values
  const std::vector<double>& jumps() const { return jumps_; }                  // T-1 values
  const std::vector<double>& acceleration_in() const { return acc_in_; }      // T-2 values
  const std::vector<double>& acceleration_out() const { return acc_out_; }    // T-2 values

  struct Summary {
    int frames = 0;
    double jump_mean = 0, jump_median = 0, jump_max = 0;
    int jump_max_frame = -1;  // t of the largest jump (the later frame; -1: fewer than 2 frames)
    double acceleration_in = 0, acceleration_out = 0;  // means (0 with fewer than 3 frames)
  };
  Summary summary() const;

 private:
  int frames_ = 0;
  Vertices in1_, in2_, out1_, out2_;  // frames t-1 and t-2
  Vertices c1_;                       // out1_ - in1_
  std::vector<double> corrections_, jumps_, acc_in_, acc_out_;
};

// Smoothing an animation's corrections over time (`resolve --sequence --smooth SIGMA`).
//
// The response answers each frame on its own: its correction C_t = A_t - I_t switches on in
// the one frame where contact begins, off where it ends, and two colliding neighbours may be
// corrected differently (jumps and the second differences above). One pass low-pass filters
// the corrections and keeps each change only where the exact detector certifies it:
//   S_t = sum_k g_k C_{t+k} / sum_k g_k over the frames t+k within r = ceil(3 sigma) of t
//         (the window cut at the ends), g_k = exp(-k^2 / (2 sigma^2));
//   every S_t from the corrections before the pass (so frames are independent within a pass,
//   run in parallel, and the result does not depend on the thread count);
//   an eligible frame (certified[t]) with S_t != C_t (by more than min_change) takes the full change S_t if its answer
//   I_t + S_t is exactly free; else the change released around the faces where it collides
//   (release_rechecks, below: the frame keeps its own correction there and the filtered one
//   elsewhere); else C_t + a (S_t - C_t) for the first share a < 1 of `shares` whose answer
//   is exactly free (SelfCollisionDetector::collides, one check each); else keeps C_t.
// So an answer that was free stays free, and an uncertified answer (certified[t] false) is
// left as it is (its correction still enters its neighbours' averages). A free frame near a
// corrected one takes part of its correction where that stays free: the correction eases in
// before contact and out after it, and the answer then differs from the input by that part.
struct SmoothOptions {
  double sigma = 1.0;                         // frames; finite, > 0
  int passes = 10;                            // >= 1
  std::vector<double> shares = {1.0, 0.5, 0.25};  // each in (0, 1], tried in order; not empty
  // > 0: before the shares, the full change, then released around the faces where it
  // collides (keep_input_detail with input I_t + S_t, start = answer = the frame's answer:
  // the vertices of the colliding faces keep their correction, their neighbours blend over
  // kDetailRamp rings; at most this many release rounds, one exact check each). Kept when
  // some of the change stays; else the shares below 1. 0: the shares alone.
  int release_rechecks = 3;
  // A change below min_change x the diagonal of inputs[0]'s bounding box at every vertex is
  // not made (nor checked): frames far from any correction stay as given, bit for bit, rather
  // than take the Gaussian's tails. >= 0 (0: every change is tried).
  double min_change = 1e-6;
};

struct SmoothedSequence {
  std::vector<Vertices> answers;  // T frames (#V x 3): the meshes as checked (or as given)
  std::vector<char> changed;      // T: answers[t] differs from the answer given
  std::vector<int> exact_checks;  // T: exact checks made for frame t over all passes
  int frames_changed = 0;
  long long total_checks = 0;
};

// inputs, answers: T frames each (#V x 3, one topology: exact's); certified: T flags, true
// where answers[t] is exactly free (a free input answered by itself included). Throws
// InvalidArgument on different frame counts or vertex counts, or options out of range.
SmoothedSequence smooth_corrections(const SelfCollisionDetector& exact, const std::vector<Vertices>& inputs,
                                    const std::vector<Vertices>& answers, const std::vector<bool>& certified,
                                    const SmoothOptions& options = {});

}  // namespace lcol
