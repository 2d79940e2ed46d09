#include "response/sequence.h"

#include <algorithm>
#include <string>
#include <utility>

#include "mesh/errors.h"
#include "mesh/stats.h"

namespace lcol {

namespace {
double mean_norm(const Vertices& d) { return d.rows() > 0 ? d.rowwise().norm().mean() : 0.0; }
}  // namespace

void SequenceMotion::add(const Vertices& in, const Vertices& out) {
  if (in.rows() != out.rows())
    throw InvalidArgument("sequence: frame " + std::to_string(frames_) + " has " + std::to_string(in.rows()) +
                          " input and " + std::to_string(out.rows()) + " answer vertices");
  if (frames_ > 0 && in.rows() != in1_.rows())
    throw InvalidArgument("sequence: frame " + std::to_string(frames_) + " has " + std::to_string(in.rows()) +
                          " vertices, the earlier frames " + std::to_string(in1_.rows()));
  Vertices C = out - in;
  corrections_.push_back(mean_norm(C));
  if (frames_ >= 1) jumps_.push_back(mean_norm(C - c1_));
  c1_ = std::move(C);
  if (frames_ >= 2) {
    acc_in_.push_back(mean_norm(in - 2 * in1_ + in2_));
    acc_out_.push_back(mean_norm(out - 2 * out1_ + out2_));
  }
  in2_ = std::move(in1_);
  out2_ = std::move(out1_);
  in1_ = in;
  out1_ = out;
  ++frames_;
}

SequenceMotion::Summary SequenceMotion::summary() const {
  Summary s;
  s.frames = frames_;
  s.jump_mean = mean(jumps_);
  s.jump_median = median(jumps_);
  if (!jumps_.empty()) {
    const auto it = std::max_element(jumps_.begin(), jumps_.end());
    s.jump_max = *it;
    s.jump_max_frame = int(it - jumps_.begin()) + 1;
  }
  s.acceleration_in = mean(acc_in_);
  s.acceleration_out = mean(acc_out_);
  return s;
}

}  // namespace lcol
