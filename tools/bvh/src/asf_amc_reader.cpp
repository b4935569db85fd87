// ASF/AMC reader (asf_amc.h): a line scanner for each file, then the conversion to a BvhClip.
#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "sparsecap/core/limits.h"
#include "sparsecap/tools/asf_amc.h"
#include "text_scan.h"

namespace sparsecap::tools {

using detail::iequals;
using detail::is_blank;
using detail::NumberStatus;
using detail::quote;

namespace {

/// Longest bone length and largest |coordinate| accepted, in file units.
constexpr double kMaxLength = 1e6;

/// One line split into words, '#' comments dropped.
struct Line {
  int number = 0;
  std::vector<std::string_view> words;
};

/// The text's lines, each split into words (blank ones kept, with no words).
std::vector<Line> split_lines(std::string_view text) {
  std::vector<Line> lines;
  std::size_t pos = 0;
  int number = 1;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view row = text.substr(pos, end - pos);
    if (const std::size_t hash = row.find('#'); hash != std::string_view::npos) row = row.substr(0, hash);
    Line line{number, {}};
    std::size_t k = 0;
    while (k < row.size()) {
      while (k < row.size() && is_blank(row[k])) ++k;
      const std::size_t start = k;
      while (k < row.size() && !is_blank(row[k])) ++k;
      if (k > start) line.words.push_back(row.substr(start, k - start));
    }
    lines.push_back(std::move(line));
    pos = end + 1;
    ++number;
  }
  return lines;
}

/// A rotation axis order as the file names it ("XYZ": X applied first) and as core composes it.
std::optional<EulerOrder> parse_axis_order(std::string_view word) {
  if (word.size() != 3) return std::nullopt;
  std::array<int, 3> axes{};
  for (std::size_t i = 0; i < 3; ++i) {
    const char c = static_cast<char>(word[i] & ~0x20);  // upper case
    if (c < 'X' || c > 'Z') return std::nullopt;
    axes[i] = c - 'X';
  }
  if (axes[0] == axes[1] || axes[1] == axes[2] || axes[0] == axes[2]) return std::nullopt;
  // R = R_a2 R_a1 R_a0: the core order lists the axes last-applied first.
  for (const EulerOrder order : kAllEulerOrders) {
    if (euler_axis(order, 0) == axes[2] && euler_axis(order, 1) == axes[1] && euler_axis(order, 2) == axes[0])
      return order;
  }
  return std::nullopt;
}

/// The rotation of three angles given per axis (x, y, z, in radians), composed in order.
Quat rotation_of(EulerOrder order, const Vec3& xyz) {
  return quat_from_euler(order, Vec3(xyz[euler_axis(order, 0)], xyz[euler_axis(order, 1)], xyz[euler_axis(order, 2)]));
}

enum class Dof : std::uint8_t { kRx, kRy, kRz, kTx, kTy, kTz };

struct Bone {
  std::string name;
  int line = 0;  ///< its begin line
  Vec3 direction = Vec3::Zero();
  double length = -1.0;
  Vec3 axis_angles = Vec3::Zero();  ///< x, y, z, file angle units
  EulerOrder axis_order = EulerOrder::kZYX;
  bool has_direction = false, has_axis = false;
  std::vector<Dof> dofs;  ///< AMC value order (root: its `order`)
  int parent = -1;        ///< bone index, -1 for the root
  std::vector<int> children;
};

/// Reads the ASF, then the AMC, then builds the clip. Every parse_* method returns false after
/// recording the first error.
class AsfAmcParser {
 public:
  AsfAmcParser(std::string_view asf, std::string_view amc, const AsfAmcReadOptions& options, AsfAmcReadResult& result)
      : asf_(split_lines(asf)), amc_(split_lines(amc)), options_(options), result_(result) {}

  bool parse() { return check_options() && parse_asf() && parse_amc() && build_clip(); }

 private:
  bool fail(int line, std::string message) {
    result_.error = TextError{line, std::move(message)};
    return false;
  }
  bool fail_amc(int line, std::string message) {
    result_.error_in_amc = true;
    return fail(line, std::move(message));
  }

  bool check_options() {
    if (!(options_.fps >= 0.0) || !std::isfinite(options_.fps) || options_.fps > 1e6) {
      return fail(0, "frame rate must be 0 (120 Hz) or a positive number up to 1e6");
    }
    return true;
  }

  bool number(const Line& line, std::size_t i, double& out, const char* what) {
    if (i >= line.words.size()) return fail(line.number, std::string("expected ") + what + ", found end of line");
    const NumberStatus status = detail::parse_double(line.words[i], out);
    if (status != NumberStatus::ok || std::fabs(out) > kMaxLength) {
      return fail(line.number,
                  std::string("expected ") + what + " (a finite number up to 1e6), found " + quote(line.words[i]));
    }
    return true;
  }

  bool vector3(const Line& line, Vec3& out, const char* what) {
    if (line.words.size() < 4) return fail(line.number, std::string(what) + " needs three numbers");
    for (int k = 0; k < 3; ++k) {
      double v = 0.0;
      if (!number(line, static_cast<std::size_t>(k) + 1, v, what)) return false;
      out[k] = static_cast<float>(v);
    }
    return true;
  }

  bool no_more(const Line& line, std::size_t used) {
    if (line.words.size() > used) return fail(line.number, "unexpected " + quote(line.words[used]));
    return true;
  }

  // ---- ASF

  bool parse_asf() {
    std::size_t i = 0;
    while (i < asf_.size() && asf_[i].words.empty()) ++i;
    if (i == asf_.size()) return fail(0, "not an ASF skeleton: the text is empty");
    if (asf_[i].words[0].front() != ':') {
      return fail(asf_[i].number,
                  "not an ASF skeleton: expected a ':' keyword such as ':version', found " + quote(asf_[i].words[0]));
    }
    bool have_root = false, have_bones = false, have_hierarchy = false;
    while (i < asf_.size()) {
      const Line& line = asf_[i];
      if (line.words.empty()) {
        ++i;
        continue;
      }
      const std::string_view key = line.words[0];
      if (key.front() != ':') return fail(line.number, "expected a ':' keyword, found " + quote(key));
      const std::size_t body = i + 1;
      std::size_t end = body;
      while (end < asf_.size() && (asf_[end].words.empty() || asf_[end].words[0].front() != ':')) ++end;
      bool ok = true;
      if (iequals(key, ":version") || iequals(key, ":name") || iequals(key, ":documentation")) {
        // Informative.
      } else if (iequals(key, ":units")) {
        ok = parse_units(body, end);
      } else if (iequals(key, ":root")) {
        ok = no_more(line, 1) && parse_root(body, end);
        have_root = true;
      } else if (iequals(key, ":bonedata")) {
        ok = no_more(line, 1) && parse_bones(body, end);
        have_bones = true;
      } else if (iequals(key, ":hierarchy")) {
        ok = no_more(line, 1) && parse_hierarchy(body, end);
        have_hierarchy = true;
      } else {
        return fail(line.number, "unknown ASF section " + quote(key) +
                                     " (known: :version, :name, :units, :documentation, :root, :bonedata, "
                                     ":hierarchy)");
      }
      if (!ok) return false;
      i = end;
    }
    if (!have_root || !have_bones || !have_hierarchy) {
      return fail(0, "the ASF lacks its :root, :bonedata or :hierarchy section");
    }
    return check_tree();
  }

  bool parse_units(std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) {
      const Line& line = asf_[i];
      if (line.words.empty()) continue;
      if (line.words.size() != 2) return fail(line.number, "a :units line is a name and a value");
      const std::string_view key = line.words[0];
      if (iequals(key, "angle")) {
        if (iequals(line.words[1], "deg")) {
          asf_degrees_ = true;
        } else if (iequals(line.words[1], "rad")) {
          asf_degrees_ = false;
        } else {
          return fail(line.number, "angle unit must be deg or rad, found " + quote(line.words[1]));
        }
      } else if (iequals(key, "length")) {
        double v = 0.0;
        if (!number(line, 1, v, "the length unit")) return false;
        if (!(v > 1e-6)) return fail(line.number, "the length unit must be positive");
        length_unit_ = v;
      } else if (iequals(key, "mass")) {
        double v = 0.0;
        if (!number(line, 1, v, "the mass unit")) return false;
      } else {
        return fail(line.number, "unknown unit " + quote(key) + " (known: mass, length, angle)");
      }
    }
    return true;
  }

  bool parse_dof_word(const Line& line, std::string_view word, std::vector<Dof>& dofs, bool root) {
    static constexpr std::array<std::pair<const char*, Dof>, 6> kNames = {
        {{"rx", Dof::kRx}, {"ry", Dof::kRy}, {"rz", Dof::kRz}, {"tx", Dof::kTx}, {"ty", Dof::kTy}, {"tz", Dof::kTz}}};
    for (const auto& [name, dof] : kNames) {
      if (!iequals(word, name)) continue;
      if (!root && static_cast<int>(dof) >= static_cast<int>(Dof::kTx)) {
        return fail(line.number, "translation dof " + quote(word) + " on a bone is not supported");
      }
      if (std::find(dofs.begin(), dofs.end(), dof) != dofs.end()) {
        return fail(line.number, "dof " + quote(word) + " listed twice");
      }
      dofs.push_back(dof);
      return true;
    }
    if (iequals(word, "l")) return fail(line.number, "the length dof 'l' is not supported");
    return fail(line.number,
                "expected a dof (rx, ry, rz" + std::string(root ? ", tx, ty, tz" : "") + "), found " + quote(word));
  }

  bool parse_root(std::size_t begin, std::size_t end) {
    root_.name = "root";
    for (std::size_t i = begin; i < end; ++i) {
      const Line& line = asf_[i];
      if (line.words.empty()) continue;
      const std::string_view key = line.words[0];
      if (iequals(key, "order")) {
        for (std::size_t k = 1; k < line.words.size(); ++k) {
          if (!parse_dof_word(line, line.words[k], root_.dofs, true)) return false;
        }
      } else if (iequals(key, "axis")) {
        const std::optional<EulerOrder> order = line.words.size() == 2 ? parse_axis_order(line.words[1]) : std::nullopt;
        if (!order) return fail(line.number, "the root's axis is an order such as XYZ");
        root_.axis_order = *order;
      } else if (iequals(key, "position")) {
        if (!vector3(line, root_position_, "the root position") || !no_more(line, 4)) return false;
      } else if (iequals(key, "orientation")) {
        if (!vector3(line, root_.axis_angles, "the root orientation") || !no_more(line, 4)) return false;
      } else {
        return fail(line.number, "unknown :root field " + quote(key) + " (known: order, axis, position, orientation)");
      }
    }
    return true;
  }

  bool parse_bones(std::size_t begin, std::size_t end) {
    std::optional<Bone> bone;
    for (std::size_t i = begin; i < end; ++i) {
      const Line& line = asf_[i];
      if (line.words.empty()) continue;
      const std::string_view key = line.words[0];
      if (!bone) {
        if (!iequals(key, "begin") || !no_more(line, 1))
          return fail(line.number, "expected 'begin', found " + quote(key));
        bone = Bone{};
        bone->line = line.number;
        continue;
      }
      if (iequals(key, "end")) {
        if (!no_more(line, 1) || !finish_bone(*bone)) return false;
        bone.reset();
      } else if (iequals(key, "id")) {
        double id = 0.0;
        if (!number(line, 1, id, "the bone id") || !no_more(line, 2)) return false;
      } else if (iequals(key, "name")) {
        if (line.words.size() != 2) return fail(line.number, "a bone name is one word");
        bone->name = std::string(line.words[1]);
      } else if (iequals(key, "direction")) {
        if (!vector3(line, bone->direction, "the bone direction") || !no_more(line, 4)) return false;
        bone->has_direction = true;
      } else if (iequals(key, "length")) {
        if (!number(line, 1, bone->length, "the bone length") || !no_more(line, 2)) return false;
        if (bone->length < 0.0) return fail(line.number, "a bone length must not be negative");
      } else if (iequals(key, "axis")) {
        if (!vector3(line, bone->axis_angles, "the bone axis")) return false;
        const std::optional<EulerOrder> order = line.words.size() == 5 ? parse_axis_order(line.words[4]) : std::nullopt;
        if (!order) return fail(line.number, "a bone axis is three angles and an order such as XYZ");
        bone->axis_order = *order;
        bone->has_axis = true;
      } else if (iequals(key, "dof")) {
        for (std::size_t k = 1; k < line.words.size(); ++k) {
          if (!parse_dof_word(line, line.words[k], bone->dofs, false)) return false;
        }
      } else if (iequals(key, "limits") || key.front() == '(') {
        // Joint limits: informative, not enforced.
      } else if (iequals(key, "bodymass") || iequals(key, "cofmass")) {
        double v = 0.0;
        if (!number(line, 1, v, "a mass value")) return false;
      } else {
        return fail(line.number, "unknown bone field " + quote(key) +
                                     " (known: id, name, direction, length, axis, dof, limits, end)");
      }
    }
    if (bone) return fail(bone->line, "bone block without its 'end'");
    return true;
  }

  bool finish_bone(Bone& bone) {
    if (bone.name.empty() || !bone.has_direction || bone.length < 0.0 || !bone.has_axis) {
      return fail(bone.line, "a bone needs a name, a direction, a length and an axis");
    }
    if (bone.name.size() > static_cast<std::size_t>(kMaxJointNameLength)) {
      return fail(bone.line,
                  "bone name " + quote(bone.name) + " longer than " + std::to_string(kMaxJointNameLength) + " bytes");
    }
    for (const char c : bone.name) {
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f || c == '{' || c == '}') {
        return fail(bone.line, "bone name " + quote(bone.name) + " holds a control character or a brace");
      }
    }
    if (iequals(bone.name, "root") || find_bone(bone.name) >= 0) {
      return fail(bone.line, "bone name " + quote(bone.name) + " used twice (or 'root')");
    }
    if (bones_.size() + 1 >= static_cast<std::size_t>(kMaxJoints)) {
      return fail(bone.line, "more than " + std::to_string(kMaxJoints - 1) + " bones");
    }
    const float norm = bone.direction.norm();
    if (bone.length > 0.0 && !(norm > 1e-6f)) return fail(bone.line, "bone " + quote(bone.name) + " has no direction");
    if (norm > 1e-6f) bone.direction /= norm;
    bones_.push_back(std::move(bone));
    return true;
  }

  int find_bone(std::string_view name) const {
    for (std::size_t b = 0; b < bones_.size(); ++b) {
      if (bones_[b].name == name) return static_cast<int>(b);
    }
    return -1;
  }

  bool parse_hierarchy(std::size_t begin, std::size_t end) {
    bool open = false, closed = false;
    for (std::size_t i = begin; i < end; ++i) {
      const Line& line = asf_[i];
      if (line.words.empty()) continue;
      if (closed) return fail(line.number, "unexpected " + quote(line.words[0]) + " after the hierarchy's 'end'");
      if (!open) {
        if (!iequals(line.words[0], "begin") || !no_more(line, 1)) {
          return fail(line.number, "expected 'begin', found " + quote(line.words[0]));
        }
        open = true;
        continue;
      }
      if (iequals(line.words[0], "end") && line.words.size() == 1) {
        closed = true;
        continue;
      }
      if (line.words.size() < 2) return fail(line.number, "a hierarchy line is a parent and its children");
      const bool parent_is_root = iequals(line.words[0], "root");
      const int parent = parent_is_root ? -1 : find_bone(line.words[0]);
      if (!parent_is_root && parent < 0) return fail(line.number, "unknown bone " + quote(line.words[0]));
      for (std::size_t k = 1; k < line.words.size(); ++k) {
        const int child = find_bone(line.words[k]);
        if (child < 0) return fail(line.number, "unknown bone " + quote(line.words[k]));
        Bone& c = bones_[static_cast<std::size_t>(child)];
        if (c.parent != -1 || child == parent || is_root_child(child)) {
          return fail(line.number, "bone " + quote(line.words[k]) + " given a parent twice (or its own)");
        }
        if (parent_is_root) {
          root_.children.push_back(child);
        } else {
          c.parent = parent;
          bones_[static_cast<std::size_t>(parent)].children.push_back(child);
        }
      }
    }
    if (!open || !closed) return fail(0, "the ASF :hierarchy is not a begin ... end block");
    return true;
  }

  bool is_root_child(int bone) const {
    return std::find(root_.children.begin(), root_.children.end(), bone) != root_.children.end();
  }

  // Depth-first order from the root; every bone must be reached (a cycle or an orphan is not).
  bool check_tree() {
    std::vector<int> stack(root_.children.rbegin(), root_.children.rend());
    while (!stack.empty()) {
      const int b = stack.back();
      stack.pop_back();
      order_.push_back(b);
      if (order_.size() > bones_.size()) return fail(0, "the ASF hierarchy has a cycle");
      const std::vector<int>& children = bones_[static_cast<std::size_t>(b)].children;
      stack.insert(stack.end(), children.rbegin(), children.rend());
    }
    if (order_.size() != bones_.size()) {
      for (const Bone& b : bones_) {
        if (std::find(order_.begin(), order_.end(), &b - bones_.data()) == order_.end()) {
          return fail(b.line, "bone " + quote(b.name) + " is not reached from the root in the :hierarchy");
        }
      }
    }
    return true;
  }

  // ---- AMC

  bool parse_amc() {
    std::size_t i = 0;
    while (i < amc_.size() && amc_[i].words.empty()) ++i;
    bool degrees = asf_degrees_;
    std::int64_t previous = -1;
    std::vector<int> seen;  // per bone (index + 1; 0 the root): the frame it was last given in
    const std::size_t values_per_frame = count_values();
    std::vector<int> column_of(bones_.size() + 1, 0);
    {
      int column = 0;
      column_of[0] = 0;
      column += static_cast<int>(root_.dofs.size());
      for (std::size_t b = 0; b < bones_.size(); ++b) {
        column_of[b + 1] = column;
        column += static_cast<int>(bones_[b].dofs.size());
      }
    }
    seen.assign(bones_.size() + 1, -1);
    for (; i < amc_.size(); ++i) {
      const Line& line = amc_[i];
      if (line.words.empty()) continue;
      const std::string_view first = line.words[0];
      if (first.front() == ':') {
        if (frame_count_ > 0) return fail_amc(line.number, "keyword " + quote(first) + " after the first frame");
        if (iequals(first, ":FULLY-SPECIFIED")) {
        } else if (iequals(first, ":DEGREES")) {
          degrees = true;
        } else if (iequals(first, ":RADIANS")) {
          degrees = false;
        } else {
          return fail_amc(line.number,
                          "unknown AMC keyword " + quote(first) + " (known: :FULLY-SPECIFIED, :DEGREES, :RADIANS)");
        }
        continue;
      }
      std::int64_t frame = 0;
      if (line.words.size() == 1 && detail::parse_int64(first, frame)) {
        if (frame_count_ > 0 && !finish_frame(seen, line.number)) return false;
        if (frame_count_ > 0 && (previous == std::numeric_limits<std::int64_t>::max() || frame != previous + 1)) {
          return fail_amc(line.number,
                          "frame " + std::to_string(frame) + " does not follow frame " + std::to_string(previous));
        }
        if (frame_count_ >= kMaxBvhFrameCount) {
          return fail_amc(line.number, "more than " + std::to_string(kMaxBvhFrameCount) + " frames");
        }
        previous = frame;
        frame_number_ = frame;
        ++frame_count_;
        values_.resize(values_.size() + values_per_frame, 0.0f);
        continue;
      }
      if (frame_count_ == 0) {
        return fail_amc(line.number,
                        "not an AMC motion: expected a frame number or a ':' keyword, found " + quote(first));
      }
      const bool is_root = iequals(first, "root");
      const int bone = is_root ? -1 : find_bone(first);
      if (!is_root && bone < 0) return fail_amc(line.number, "unknown bone " + quote(first));
      const auto slot = static_cast<std::size_t>(bone + 1);
      const std::vector<Dof>& dofs = is_root ? root_.dofs : bones_[slot - 1].dofs;
      if (seen[slot] == frame_count_) return fail_amc(line.number, "bone " + quote(first) + " given twice in a frame");
      seen[slot] = frame_count_;
      if (line.words.size() != dofs.size() + 1) {
        return fail_amc(line.number, "bone " + quote(first) + " has " + std::to_string(dofs.size()) + " dofs, found " +
                                         std::to_string(line.words.size() - 1) + " values");
      }
      float* out = values_.data() + (values_.size() - values_per_frame) + column_of[slot];
      for (std::size_t k = 0; k < dofs.size(); ++k) {
        double v = 0.0;
        if (!number(line, k + 1, v, "a dof value")) {
          result_.error_in_amc = true;
          return false;
        }
        const bool angle = static_cast<int>(dofs[k]) < static_cast<int>(Dof::kTx);
        out[k] = static_cast<float>(angle && degrees ? degrees_to_radians(v) : v);
      }
    }
    if (frame_count_ == 0) return fail_amc(0, "the AMC holds no frame");
    return finish_frame(seen, amc_.empty() ? 0 : amc_.back().number);
  }

  std::size_t count_values() const {
    std::size_t n = root_.dofs.size();
    for (const Bone& b : bones_) n += b.dofs.size();
    return n;
  }

  // Every bone with dofs was given in the frame just read.
  bool finish_frame(const std::vector<int>& seen, int line) {
    for (std::size_t slot = 0; slot < seen.size(); ++slot) {
      const Bone& b = slot == 0 ? root_ : bones_[slot - 1];
      if (!b.dofs.empty() && seen[slot] != frame_count_) {
        return fail_amc(line, "frame " + std::to_string(frame_number_) + " lacks bone " + quote(b.name));
      }
    }
    return true;
  }

  static double degrees_to_radians(double d) { return d * (3.14159265358979323846 / 180.0); }

  // ---- the clip

  Quat axis_rotation(const Bone& b) const {
    const Vec3 a = asf_degrees_ ? Vec3(b.axis_angles * static_cast<float>(degrees_to_radians(1.0))) : b.axis_angles;
    return rotation_of(b.axis_order, a);
  }

  bool build_clip() {
    BvhClip& clip = result_.clip;
    const std::size_t values_per_frame = count_values();
    // Joints: the root, then the bones in depth-first order.
    std::vector<int> joint_of(bones_.size(), -1);
    BvhJoint root;
    root.name = "root";
    root.parent = -1;
    root.offset = root_position_;
    root.channels = {BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition,
                     BvhChannel::kZrotation, BvhChannel::kYrotation, BvhChannel::kXrotation};
    clip.joints.push_back(root);
    for (const int b : order_) {
      const Bone& bone = bones_[static_cast<std::size_t>(b)];
      BvhJoint j;
      j.name = bone.name;
      j.parent = bone.parent < 0 ? 0 : joint_of[static_cast<std::size_t>(bone.parent)];
      j.offset = bone.parent < 0 ? Vec3::Zero()
                                 : Vec3(bones_[static_cast<std::size_t>(bone.parent)].direction *
                                        static_cast<float>(bones_[static_cast<std::size_t>(bone.parent)].length));
      if (!bone.dofs.empty()) j.channels = {BvhChannel::kZrotation, BvhChannel::kYrotation, BvhChannel::kXrotation};
      if (bone.children.empty()) {
        j.has_end_site = true;
        j.end_site_offset = bone.direction * static_cast<float>(bone.length);
      }
      joint_of[static_cast<std::size_t>(b)] = static_cast<int>(clip.joints.size());
      clip.joints.push_back(std::move(j));
    }
    if (const std::optional<TextError> e = check_bvh_hierarchy(clip)) return fail(0, e->message);
    // Motion: per frame the root's translation and every joint's local rotation C M C^-1.
    std::vector<Quat> axis(bones_.size()), axis_inverse(bones_.size());
    for (std::size_t b = 0; b < bones_.size(); ++b) {
      axis[b] = axis_rotation(bones_[b]);
      axis_inverse[b] = axis[b].conjugate();
    }
    const Quat root_axis = axis_rotation(root_);
    const auto columns = static_cast<std::size_t>(clip.channel_count());
    clip.motion.assign(static_cast<std::size_t>(frame_count_) * columns, 0.0f);
    const auto euler_degrees = [](const Quat& q) {
      const Vec3 zyx = euler_from_quat(EulerOrder::kZYX, q.normalized());
      return Vec3(zyx * static_cast<float>(180.0 / 3.14159265358979323846));
    };
    for (int f = 0; f < frame_count_; ++f) {
      const float* in = values_.data() + static_cast<std::size_t>(f) * values_per_frame;
      float* out = clip.motion.data() + static_cast<std::size_t>(f) * columns;
      Vec3 rotation = Vec3::Zero(), translation = Vec3::Zero();
      for (std::size_t k = 0; k < root_.dofs.size(); ++k) {
        const int d = static_cast<int>(root_.dofs[k]);
        (d < 3 ? rotation[d] : translation[d - 3]) = in[k];
      }
      in += root_.dofs.size();
      const Vec3 root_angles =
          euler_degrees(root_axis * rotation_of(root_.axis_order, rotation) * root_axis.conjugate());
      out[0] = translation.x();
      out[1] = translation.y();
      out[2] = translation.z();
      out[3] = root_angles[0];
      out[4] = root_angles[1];
      out[5] = root_angles[2];
      // Bone values are in ASF bone order; the joints in depth-first order.
      std::vector<const float*> bone_values(bones_.size());
      for (std::size_t b = 0; b < bones_.size(); ++b) {
        bone_values[b] = in;
        in += bones_[b].dofs.size();
      }
      std::size_t column = 6;
      for (const int b : order_) {
        const Bone& bone = bones_[static_cast<std::size_t>(b)];
        if (bone.dofs.empty()) continue;
        Vec3 m = Vec3::Zero();
        for (std::size_t k = 0; k < bone.dofs.size(); ++k) m[static_cast<int>(bone.dofs[k])] = bone_values[b][k];
        const auto bi = static_cast<std::size_t>(b);
        const Vec3 angles = euler_degrees(axis[bi] * rotation_of(bone.axis_order, m) * axis_inverse[bi]);
        out[column] = angles[0];
        out[column + 1] = angles[1];
        out[column + 2] = angles[2];
        column += 3;
      }
    }
    clip.frame_count = frame_count_;
    clip.frame_time_s = 1.0 / (options_.fps > 0.0 ? options_.fps : 120.0);
    clip.first_file_frame = 0;
    result_.metres_per_unit = static_cast<float>(0.0254 / length_unit_);
    if (const std::optional<TextError> e = check_bvh_clip(clip)) return fail_amc(0, e->message);
    return true;
  }

  std::vector<Line> asf_, amc_;
  const AsfAmcReadOptions& options_;
  AsfAmcReadResult& result_;
  Bone root_;
  Vec3 root_position_ = Vec3::Zero();
  std::vector<Bone> bones_;
  std::vector<int> order_;  ///< bones in depth-first order
  bool asf_degrees_ = true;
  double length_unit_ = 1.0;
  int frame_count_ = 0;
  std::int64_t frame_number_ = 0;  ///< the AMC's number of the frame being read
  std::vector<float> values_;      ///< per frame: the root's dof values, then each bone's (ASF order), radians
};

bool has_extension(const std::filesystem::path& path, std::string_view extension) {
  return iequals(path.extension().string(), extension);
}

}  // namespace

AsfAmcReadResult read_asf_amc(std::string_view asf_text, std::string_view amc_text, const AsfAmcReadOptions& options) {
  AsfAmcReadResult result;
  AsfAmcParser parser(asf_text, amc_text, options, result);
  if (!parser.parse()) {
    result.clip = BvhClip{};
    result.metres_per_unit = 0.0f;
  }
  return result;
}

AsfAmcReadResult read_asf_amc_files(const std::filesystem::path& asf, const std::filesystem::path& amc,
                                    const AsfAmcReadOptions& options) {
  std::string asf_text, amc_text;
  AsfAmcReadResult result;
  if (const std::optional<std::string> failure = detail::read_whole_file(asf, asf_text)) {
    result.error = TextError{0, *failure};
    return result;
  }
  if (const std::optional<std::string> failure = detail::read_whole_file(amc, amc_text)) {
    result.error = TextError{0, *failure};
    result.error_in_amc = true;
    return result;
  }
  return read_asf_amc(asf_text, amc_text, options);
}

bool is_amc_path(const std::filesystem::path& path) { return has_extension(path, ".amc"); }
bool is_asf_path(const std::filesystem::path& path) { return has_extension(path, ".asf"); }

std::optional<std::filesystem::path> find_asf_for_amc(const std::filesystem::path& amc) {
  const std::string stem = amc.stem().string();
  const std::filesystem::path folder = amc.parent_path();
  std::error_code ec;
  if (const std::size_t underscore = stem.find('_'); underscore != std::string::npos) {
    const std::filesystem::path named = folder / (stem.substr(0, underscore) + ".asf");
    if (std::filesystem::is_regular_file(named, ec)) return named;
  }
  std::optional<std::filesystem::path> only;
  for (std::filesystem::directory_iterator it(folder.empty() ? "." : folder, ec), end; !ec && it != end;
       it.increment(ec)) {
    if (!is_asf_path(it->path())) continue;
    if (only) return std::nullopt;
    only = it->path();
  }
  return only;
}

}  // namespace sparsecap::tools
