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
#pragma once
#include <vector>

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

}  // namespace lcol
