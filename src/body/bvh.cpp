#include "body/bvh.h"

#include <cctype>
#include <charconv>
#include <cmath>

#include "mesh/errors.h"
#include "mesh/input_file.h"

namespace lcol {

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// Whitespace tokenizer over the whole text that knows the line of every token.
class Tokens {
 public:
  Tokens(std::string path, const std::string& text) : path_(std::move(path)), text_(text) {}

  bool next(std::string_view& tok) {
    skip_space();
    if (pos_ >= text_.size()) return false;
    const size_t b = pos_;
    while (pos_ < text_.size() && !std::isspace((unsigned char)text_[pos_])) ++pos_;
    tok = std::string_view(text_).substr(b, pos_ - b);
    tok_line_ = line_;
    return true;
  }
  std::string_view expect(const char* what) {
    std::string_view t;
    if (!next(t)) fail(std::string("unexpected end of file, expected ") + what);
    return t;
  }
  double number(const char* what) {
    const std::string_view t = expect(what);
    return to_number(t, what);
  }
  double to_number(std::string_view t, const char* what) const {
    double x = 0;
    const char* b = t.data();
    if (!t.empty() && t[0] == '+') ++b;
    auto r = std::from_chars(b, t.data() + t.size(), x);
    if (r.ec != std::errc() || r.ptr != t.data() + t.size())
      fail(std::string("expected ") + what + ", found '" + std::string(t) + "'");
    if (!std::isfinite(x)) fail(std::string(what) + " is not finite");
    return x;
  }
  // The rest of the current line (after the last token), trimmed; advances past it.
  std::string_view rest_of_line() {
    size_t b = pos_;
    while (b < text_.size() && (text_[b] == ' ' || text_[b] == '\t')) ++b;
    size_t e = b;
    while (e < text_.size() && text_[e] != '\n') ++e;
    pos_ = e;
    size_t t = e;
    while (t > b && std::isspace((unsigned char)text_[t - 1])) --t;
    tok_line_ = line_;
    return std::string_view(text_).substr(b, t - b);
  }
  // Next non-empty line (trimmed), or false at the end.
  bool next_line(std::string_view& out) {
    while (pos_ < text_.size()) {
      if (text_[pos_] == '\n') {
        ++line_;
        ++pos_;
        continue;
      }
      std::string_view l = rest_of_line();
      if (!l.empty()) {
        out = l;
        return true;
      }
    }
    return false;
  }
  [[noreturn]] void fail(const std::string& detail) const {
    throw ParseError(path_, tok_line_, detail);
  }
  std::int64_t line() const { return tok_line_; }

 private:
  void skip_space() {
    while (pos_ < text_.size() && std::isspace((unsigned char)text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }
  std::string path_;
  const std::string& text_;
  size_t pos_ = 0;
  std::int64_t line_ = 1, tok_line_ = 1;
};

bool parse_channel(std::string_view t, BvhChannel& c) {
  static const std::pair<const char*, BvhChannel> names[] = {
      {"Xposition", BvhChannel::Xposition}, {"Yposition", BvhChannel::Yposition},
      {"Zposition", BvhChannel::Zposition}, {"Xrotation", BvhChannel::Xrotation},
      {"Yrotation", BvhChannel::Yrotation}, {"Zrotation", BvhChannel::Zrotation}};
  for (auto& [n, v] : names)
    if (t == n) {
      c = v;
      return true;
    }
  return false;
}

}  // namespace

int BvhMotion::find(const std::string& name) const {
  for (size_t i = 0; i < joints.size(); ++i)
    if (joints[i].name == name) return int(i);
  return -1;
}

Eigen::Matrix3d BvhMotion::local_rotation(int frame, int joint) const {
  const BvhJoint& j = joints[size_t(joint)];
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  for (size_t k = 0; k < j.channels.size(); ++k) {
    Vec3 axis;
    switch (j.channels[k]) {
      case BvhChannel::Xrotation: axis = Vec3::UnitX(); break;
      case BvhChannel::Yrotation: axis = Vec3::UnitY(); break;
      case BvhChannel::Zrotation: axis = Vec3::UnitZ(); break;
      default: continue;
    }
    const double a = value(frame, j.first_channel + int(k)) * kDeg;
    R = R * Eigen::AngleAxisd(a, axis).toRotationMatrix();
  }
  return R;
}

std::vector<Vec3> BvhMotion::rest_positions() const {
  std::vector<Vec3> p(joints.size());
  for (size_t i = 0; i < joints.size(); ++i)
    p[i] = (joints[i].parent >= 0 ? p[size_t(joints[i].parent)] : Vec3(Vec3::Zero())) +
           joints[i].offset;
  return p;
}

std::vector<Eigen::Matrix3d> BvhMotion::world_rotations(int frame) const {
  std::vector<Eigen::Matrix3d> W(joints.size());
  for (size_t i = 0; i < joints.size(); ++i) {
    const Eigen::Matrix3d L = local_rotation(frame, int(i));
    W[i] = joints[i].parent >= 0 ? Eigen::Matrix3d(W[size_t(joints[i].parent)] * L) : L;
  }
  return W;
}

BvhMotion read_bvh(const std::string& path) {
  const std::string text = read_input_file(path);
  Tokens tk(path, text);
  BvhMotion m;
  m.file = path;
  std::string_view t;
  if (!tk.next(t)) throw ParseError(path, 1, "empty file, expected HIERARCHY");
  if (t != "HIERARCHY") tk.fail("expected HIERARCHY, found '" + std::string(t) + "'");

  // Stack of open blocks: joint index, or -2 for an End Site.
  std::vector<int> open;
  bool expect_brace = false;
  int pending = -1;  // joint (or -2) whose '{' is expected next
  bool done = false;
  while (!done) {
    t = tk.expect("a HIERARCHY keyword or MOTION");
    if (expect_brace) {
      if (t != "{") tk.fail("expected '{', found '" + std::string(t) + "'");
      open.push_back(pending);
      expect_brace = false;
      continue;
    }
    if (t == "ROOT" || t == "JOINT") {
      if (t == "ROOT" && !open.empty()) tk.fail("ROOT inside a joint block");
      if (t == "JOINT" && (open.empty() || open.back() < 0))
        tk.fail("JOINT outside a joint block");
      BvhJoint j;
      j.name = std::string(tk.rest_of_line());
      if (j.name.empty()) tk.fail("joint without a name");
      j.parent = open.empty() ? -1 : open.back();
      pending = int(m.joints.size());
      m.joints.push_back(std::move(j));
      expect_brace = true;
    } else if (t == "End") {
      std::string_view s = tk.expect("Site");
      if (s != "Site") tk.fail("expected 'End Site', found 'End " + std::string(s) + "'");
      if (open.empty() || open.back() < 0) tk.fail("End Site outside a joint block");
      if (m.joints[size_t(open.back())].has_end_site) tk.fail("second End Site in one joint");
      m.joints[size_t(open.back())].has_end_site = true;
      pending = -2 - open.back();  // remember the owner
      expect_brace = true;
    } else if (t == "}") {
      if (open.empty()) tk.fail("unbalanced '}'");
      open.pop_back();
    } else if (t == "OFFSET") {
      if (open.empty()) tk.fail("OFFSET outside a block");
      Vec3 o;
      for (int k = 0; k < 3; ++k) o[k] = tk.number("an OFFSET coordinate");
      if (open.back() >= 0)
        m.joints[size_t(open.back())].offset = o;
      else
        m.joints[size_t(-2 - open.back())].end_offset = o;
    } else if (t == "CHANNELS") {
      if (open.empty() || open.back() < 0) tk.fail("CHANNELS outside a joint block");
      BvhJoint& j = m.joints[size_t(open.back())];
      if (!j.channels.empty()) tk.fail("second CHANNELS line for joint '" + j.name + "'");
      const double n = tk.number("a channel count");
      if (n != std::floor(n) || n < 0 || n > 6)
        tk.fail("channel count must be an integer in 0..6");
      j.first_channel = m.num_channels;
      for (int k = 0; k < int(n); ++k) {
        std::string_view c = tk.expect("a channel name");
        BvhChannel ch;
        if (!parse_channel(c, ch)) tk.fail("unknown channel '" + std::string(c) + "'");
        for (BvhChannel prev : j.channels)
          if (prev == ch) tk.fail("channel '" + std::string(c) + "' listed twice");
        j.channels.push_back(ch);
      }
      m.num_channels += int(n);
    } else if (t == "MOTION") {
      if (!open.empty()) tk.fail("MOTION before every joint block was closed");
      done = true;
    } else {
      tk.fail("unexpected '" + std::string(t) + "' in HIERARCHY");
    }
  }
  if (m.joints.empty()) tk.fail("no joints before MOTION");
  for (size_t i = 1; i < m.joints.size(); ++i)
    if (m.joints[i].parent < 0) tk.fail("more than one ROOT");

  t = tk.expect("Frames:");
  if (t != "Frames:") tk.fail("expected 'Frames:', found '" + std::string(t) + "'");
  const double nf = tk.number("a frame count");
  if (nf != std::floor(nf) || nf < 0 || nf > 1e8) tk.fail("frame count must be a non-negative integer");
  m.num_frames = int(nf);
  t = tk.expect("Frame Time:");
  std::string_view t2 = tk.expect("Time:");
  if (t != "Frame" || t2 != "Time:") tk.fail("expected 'Frame Time:'");
  m.frame_time = tk.number("a frame time");
  if (m.frame_time < 0) tk.fail("negative frame time");
  if (!tk.rest_of_line().empty()) tk.fail("unexpected text after the frame time");

  // Frames: one line each, exactly num_channels numbers.
  if (double(m.num_frames) * double(m.num_channels) > double(text.size()))
    tk.fail("frame count " + std::to_string(m.num_frames) + " cannot fit in the file");
  m.values.reserve(size_t(m.num_frames) * size_t(m.num_channels));
  std::string_view line;
  int frames = 0;
  while (tk.next_line(line)) {
    if (frames == m.num_frames)
      tk.fail("more frame lines than 'Frames: " + std::to_string(m.num_frames) + "'");
    int count = 0;
    size_t p = 0;
    while (p < line.size()) {
      while (p < line.size() && std::isspace((unsigned char)line[p])) ++p;
      if (p >= line.size()) break;
      size_t e = p;
      while (e < line.size() && !std::isspace((unsigned char)line[e])) ++e;
      if (count == m.num_channels)
        tk.fail("frame " + std::to_string(frames + 1) + ": more than " +
                std::to_string(m.num_channels) + " values");
      m.values.push_back(tk.to_number(line.substr(p, e - p), "a channel value"));
      ++count;
      p = e;
    }
    if (count != m.num_channels)
      tk.fail("frame " + std::to_string(frames + 1) + ": expected " +
              std::to_string(m.num_channels) + " values, found " + std::to_string(count));
    ++frames;
  }
  if (frames != m.num_frames)
    throw ParseError(path, tk.line(),
                     "expected " + std::to_string(m.num_frames) + " frames, found " +
                         std::to_string(frames));
  return m;
}

}  // namespace lcol
