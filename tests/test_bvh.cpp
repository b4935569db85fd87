// BVH reader, writer and conversion on hand-written files: a corpus of broken files (each
// rejected on the right line), line endings, unusual channel layouts checked through FK,
// bit-exact write/read round trips, Pose -> clip -> Pose for every Euler order, the power-loss
// and frame options, the clips.tsv parser, and the ASF/AMC reader (which reads into the same
// clips) on a hand-written skeleton and its broken variants.
#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <span>
#include <string>
#include <vector>

#include <unistd.h>

#include "bvh_test_helpers.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/platform/bvh_writer.h"
#include "sparsecap/tools/asf_amc.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"
#include "sparsecap/tools/bvh_repair.h"
#include "sparsecap/tools/clip_manifest.h"

using namespace sparsecap;
using namespace sparsecap::tools;
using sparsecap::test::check_same_clip;
using sparsecap::test::error_text;

namespace {

// A small valid file; the broken corpus edits single lines of it (line numbers in comments).
const std::vector<std::string> kBaseLines = {
    "HIERARCHY",                                                                 // 1
    "ROOT hip",                                                                  // 2
    "{",                                                                         // 3
    "\tOFFSET 0 0 0",                                                            // 4
    "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",  // 5
    "\tJOINT spine",                                                             // 6
    "\t{",                                                                       // 7
    "\t\tOFFSET 0 10 0",                                                         // 8
    "\t\tCHANNELS 3 Zrotation Xrotation Yrotation",                              // 9
    "\t\tEnd Site",                                                              // 10
    "\t\t{",                                                                     // 11
    "\t\t\tOFFSET 0 5 0",                                                        // 12
    "\t\t}",                                                                     // 13
    "\t}",                                                                       // 14
    "}",                                                                         // 15
    "MOTION",                                                                    // 16
    "Frames: 2",                                                                 // 17
    "Frame Time: 0.0333333",                                                     // 18
    "1 2 3 4 5 6 7 8 9",                                                         // 19
    "9 8 7 6 5 4 3 2 1",                                                         // 20
};

std::string join(const std::vector<std::string>& lines, const char* eol = "\n") {
  std::string text;
  for (const std::string& line : lines) text += line + eol;
  return text;
}

/// kBaseLines with line `number` (1-based) replaced by `text`.
std::vector<std::string> replaced(int number, const std::string& text) {
  std::vector<std::string> lines = kBaseLines;
  lines[static_cast<std::size_t>(number - 1)] = text;
  return lines;
}

/// kBaseLines without line `number`.
std::vector<std::string> removed(int number) {
  std::vector<std::string> lines = kBaseLines;
  lines.erase(lines.begin() + (number - 1));
  return lines;
}

/// kBaseLines cut after line `count`.
std::vector<std::string> first_lines(int count) { return {kBaseLines.begin(), kBaseLines.begin() + count}; }

struct BrokenCase {
  const char* what;
  std::vector<std::string> lines;
  int line;             // the line the error must name
  const char* message;  // a part of the message that says what was expected
};

std::vector<BrokenCase> broken_corpus() {
  std::vector<std::string> extra_frame = kBaseLines;
  extra_frame.push_back("0 0 0 0 0 0 0 0 0");
  std::vector<std::string> second_end_site = kBaseLines;
  second_end_site.insert(second_end_site.begin() + 13, {"\t\tEnd Site", "\t\t{", "\t\t\tOFFSET 0 1 0", "\t\t}"});
  std::vector<std::string> second_root = kBaseLines;
  second_root.insert(second_root.begin() + 15, {"ROOT other", "{", "\tOFFSET 0 0 0", "}"});
  return {
      {"empty file", {}, 1, "expected 'HIERARCHY'"},
      {"misspelt HIERARCHY", replaced(1, "HIERARCHI"), 1, "expected 'HIERARCHY'"},
      {"no ROOT", replaced(2, "JOINT hip"), 2, "expected 'ROOT'"},
      {"ROOT without a name", replaced(2, "ROOT"), 2, "expected a joint name after ROOT"},
      {"missing opening brace", removed(7), 7, "expected '{'"},
      {"missing closing brace", removed(14), 15, "expected 'JOINT', 'End Site' or '}' closing joint 'hip'"},
      {"joint name with a space", replaced(6, "\tJOINT lower spine"), 6, "expected '{' after joint name 'lower'"},
      {"missing OFFSET", removed(8), 8, "expected 'OFFSET' in joint 'spine'"},
      {"OFFSET with two numbers", replaced(8, "\t\tOFFSET 0 10"), 8, "needs 3 numbers, found 2"},
      {"OFFSET with four numbers", replaced(8, "\t\tOFFSET 0 10 0 4"), 8, "takes 3 numbers, found a fourth"},
      {"non-numeric OFFSET", replaced(8, "\t\tOFFSET 0 ten 0"), 8,
       "expected a number in OFFSET of joint 'spine', found 'ten'"},
      {"non-finite OFFSET", replaced(4, "\tOFFSET 0 inf 0"), 4, "expected a finite number"},
      {"CHANNELS lists fewer names than its count", replaced(9, "\t\tCHANNELS 4 Zrotation Xrotation Yrotation"), 9,
       "CHANNELS says 4 but lists 3"},
      {"CHANNELS lists more names than its count", replaced(9, "\t\tCHANNELS 2 Zrotation Xrotation Yrotation"), 9,
       "CHANNELS says 2 but lists more"},
      {"channel count above 6", replaced(9, "\t\tCHANNELS 7 Zrotation Xrotation Yrotation"), 9,
       "channel count must be 0 to 6, found 7"},
      {"non-numeric channel count", replaced(9, "\t\tCHANNELS three Zrotation Xrotation Yrotation"), 9,
       "expected the channel count (0 to 6)"},
      {"unknown channel", replaced(9, "\t\tCHANNELS 3 Zrotation Wrotation Yrotation"), 9,
       "unknown channel 'Wrotation': expected Xposition"},
      {"channel listed twice", replaced(9, "\t\tCHANNELS 3 Zrotation Xrotation Zrotation"), 9, "listed twice"},
      {"duplicate joint name", replaced(6, "\tJOINT hip"), 6, "duplicate joint name 'hip' (first declared on line 2)"},
      {"joint name too long", replaced(6, "\tJOINT " + std::string(64, 'n')), 6, "is 64 bytes long; at most 63"},
      {"two End Sites", second_end_site, 14, "already has an End Site"},
      {"End without Site", replaced(10, "\t\tEnd"), 10, "expected 'Site' after 'End'"},
      {"end of file in the hierarchy", first_lines(9), 9,
       "unexpected end of file: expected 'JOINT', 'End Site' or '}' closing joint 'spine'"},
      {"end of file in OFFSET",
       {"HIERARCHY", "ROOT hip", "{", "\tOFFSET 0 0"},
       4,
       "unexpected end of file: expected 3 numbers"},
      {"end of file in CHANNELS",
       {"HIERARCHY", "ROOT hip", "{", "\tOFFSET 0 0 0", "\tCHANNELS 2 Xrotation"},
       5,
       "unexpected end of file: expected a channel name"},
      {"end of file before MOTION", first_lines(15), 15, "unexpected end of file: expected 'MOTION'"},
      {"misspelt MOTION", replaced(16, "MOTON"), 16, "expected 'MOTION' after the hierarchy"},
      {"a second ROOT", second_root, 16, "only one root joint"},
      {"missing Frames:", replaced(17, "Frame: 2"), 17, "expected 'Frames:' after MOTION"},
      {"non-integer frame count", replaced(17, "Frames: 2.5"), 17, "expected the frame count (a whole number)"},
      {"negative frame count", replaced(17, "Frames: -1"), 17, "frame count must be 0 to 10000000, found -1"},
      {"absurd frame count", replaced(17, "Frames: 20000000"), 17, "frame count must be 0 to 10000000, found 20000000"},
      {"frame count past int64", replaced(17, "Frames: 99999999999999999999999"), 17, "expected the frame count"},
      {"missing Frame Time", removed(18), 18, "expected 'Frame Time:'"},
      {"zero frame time", replaced(18, "Frame Time: 0"), 18, "expected the frame time (a positive number of seconds)"},
      {"negative frame time", replaced(18, "Frame Time: -0.01"), 18, "a positive number of seconds"},
      {"non-numeric frame time", replaced(18, "Frame Time: fast"), 18, "found 'fast'"},
      {"text after the frame time", replaced(18, "Frame Time: 0.03 x"), 18,
       "expected the end of the line after the frame time"},
      {"non-numeric value", replaced(20, "9 8 7 6 x 4 3 2 1"), 20,
       "expected a number in frame 1 (channel 4), found 'x'"},
      {"NaN value", replaced(19, "1 2 3 nan 5 6 7 8 9"), 19, "expected a finite number in frame 0 (channel 3)"},
      {"value out of float range", replaced(19, "1 2 3 1e39 5 6 7 8 9"), 19, "out of float range"},
      {"too many values on a line", replaced(19, "1 2 3 4 5 6 7 8 9 10 11"), 19,
       "frame 0 has too many values: expected 9, found 11"},
      {"incomplete frame line", replaced(20, "9 8 7"), 20, "frame 1 is incomplete: expected 9 values, found 3"},
      {"missing frame line", removed(20), 19,
       "Frames: declares 2 frames but only 1 frame lines follow (frame 1 is missing)"},
      {"extra frame line", extra_frame, 21, "more frame lines than the 2 that Frames: declares"},
  };
}

std::string too_many_joints_file(int joints) {
  std::vector<std::string> lines = {"HIERARCHY", "ROOT j0", "{", "OFFSET 0 0 0",
                                    "CHANNELS 3 Zrotation Xrotation Yrotation"};
  for (int j = 1; j < joints; ++j) {
    lines.push_back("JOINT j" + std::to_string(j));
    lines.push_back("{");
    lines.push_back("OFFSET 0 1 0");
    lines.push_back("}");
  }
  lines.push_back("}");
  lines.push_back("MOTION");
  lines.push_back("Frames: 0");
  lines.push_back("Frame Time: 0.01");
  return join(lines);
}

Quat random_quat(std::mt19937& rng) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  return Quat(n(rng), n(rng), n(rng), n(rng)).normalized();
}

/// count poses of skeleton: random joint rotations, the root translated up to travel metres
/// along each axis.
std::vector<Pose> random_poses(const Skeleton& skeleton, int count, std::mt19937& rng, float travel) {
  std::uniform_real_distribution<float> along(-travel, travel);
  std::vector<Pose> poses;
  for (int f = 0; f < count; ++f) {
    Pose pose = Pose::rest(skeleton);
    for (int j = 0; j < skeleton.joint_count(); ++j)
      pose.local_rotations[static_cast<std::size_t>(j)] = random_quat(rng);
    pose.local_translations[0] = Vec3(along(rng), along(rng), along(rng));
    poses.push_back(pose);
  }
  return poses;
}

std::vector<Transform> world_transforms(const Skeleton& skeleton, const Pose& pose) {
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  const ForwardKinematicsJob fk{&skeleton, &pose, world};
  REQUIRE(fk.run() == Result::ok);
  return world;
}

void check_near(const Vec3& actual, const Vec3& expected, float tolerance = 1e-5f) {
  CAPTURE(actual.transpose());
  CAPTURE(expected.transpose());
  CHECK((actual - expected).norm() < tolerance);
}

}  // namespace

TEST_CASE("the base file of the broken corpus is valid") {
  const BvhReadResult read = read_bvh(join(kBaseLines));
  REQUIRE_MESSAGE(read.ok(), error_text(read.error, "base"));
  CHECK(read.clip.joints.size() == 2);
  CHECK(read.clip.frame_count == 2);
  CHECK(read.clip.channel_count() == 9);
  CHECK(read.warnings.empty());
}

TEST_CASE("every broken file is rejected on the right line, with LF and with CRLF endings") {
  for (const BrokenCase& c : broken_corpus()) {
    for (const char* eol : {"\n", "\r\n"}) {
      const std::string what = std::string(c.what) + (eol[0] == '\r' ? ", CRLF" : ", LF");
      CAPTURE(what);
      const BvhReadResult read = read_bvh(join(c.lines, eol));
      REQUIRE_FALSE(read.ok());
      CHECK(read.error->line == c.line);
      CAPTURE(read.error->message);
      CHECK(read.error->message.find(c.message) != std::string::npos);
      CHECK(read.clip.joints.empty());
    }
  }
}

TEST_CASE("a file without a final line feed reports end-of-file errors on its last line") {
  const std::string text = join(first_lines(9));
  const BvhReadResult read = read_bvh(text.substr(0, text.size() - 1));
  REQUIRE_FALSE(read.ok());
  CHECK(read.error->line == 9);
}

TEST_CASE("more than kMaxJoints joints are rejected on the first joint too many") {
  const BvhReadResult fine = read_bvh(too_many_joints_file(kMaxJoints));
  REQUIRE_MESSAGE(fine.ok(), error_text(fine.error, "128 joints"));
  CHECK(fine.clip.joints.size() == static_cast<std::size_t>(kMaxJoints));
  const BvhReadResult read = read_bvh(too_many_joints_file(kMaxJoints + 1));
  REQUIRE_FALSE(read.ok());
  // The 129th joint (j128) is declared on line 6 + 4 * 127.
  CHECK(read.error->line == 6 + 4 * (kMaxJoints - 1));
  CHECK(read.error->message.find("too many joints: at most 128") != std::string::npos);
}

TEST_CASE("LF, CRLF and mixed line endings, tabs and extra spaces parse identically") {
  const std::string lf = join(kBaseLines);
  const std::string crlf = join(kBaseLines, "\r\n");
  std::string mixed;
  for (std::size_t i = 0; i < kBaseLines.size(); ++i) mixed += kBaseLines[i] + (i % 2 ? "\r\n" : "\n");
  std::string spaced;
  for (const std::string& line : kBaseLines) {
    std::string s;
    for (const char c : line) s += (c == ' ') ? std::string(" \t  ") : std::string(1, c);
    spaced += "  " + s + " \t\r\n\r\n";
  }
  const BvhReadResult reference = read_bvh(lf);
  REQUIRE(reference.ok());
  for (const std::string* text : std::array<const std::string*, 3>{&crlf, &mixed, &spaced}) {
    const BvhReadResult read = read_bvh(*text);
    REQUIRE_MESSAGE(read.ok(), error_text(read.error, "variant"));
    check_same_clip(read.clip, reference.clip);
  }
}

TEST_CASE("a 6-channel non-root joint and an interleaved channel order convert as BVH means them") {
  // Units: cm. Frame 1 rotates the root 90 degrees about Z, moves `child` by its own position
  // channels and rotates it 90 degrees about X; `odd` lists "Yrotation Xposition Zrotation",
  // so R = Ry * Rz and its translation is OFFSET + (Xposition, 0, 0).
  const std::string text =
      "HIERARCHY\n"
      "ROOT root\n"
      "{\n"
      "  OFFSET 0 0 0\n"
      "  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
      "  JOINT child\n"
      "  {\n"
      "    OFFSET 0 10 0\n"
      "    CHANNELS 6 Zrotation Yrotation Xrotation Xposition Yposition Zposition\n"
      "    JOINT odd\n"
      "    {\n"
      "      OFFSET 10 0 0\n"
      "      CHANNELS 3 Yrotation Xposition Zrotation\n"
      "      End Site\n"
      "      {\n"
      "        OFFSET 0 5 0\n"
      "      }\n"
      "    }\n"
      "  }\n"
      "}\n"
      "MOTION\n"
      "Frames: 2\n"
      "Frame Time: 0.04\n"
      "100 0 0  0 0 0   0 0 0 0 0 0  0 0 0\n"
      "0 0 0  90 0 0    0 0 90 5 0 0  90 2 90\n";
  const BvhReadResult read = read_bvh(text);
  REQUIRE_MESSAGE(read.ok(), error_text(read.error, "hand-made"));
  const BvhClip& clip = read.clip;
  REQUIRE(clip.joints.size() == 3);
  CHECK(clip.joints[1].channels.size() == 6);
  CHECK(clip.joints[2].channels ==
        std::vector<BvhChannel>{BvhChannel::kYrotation, BvhChannel::kXposition, BvhChannel::kZrotation});
  CHECK(bvh_rotation_order(clip.joints[2].channels) == EulerOrder::kYZX);
  CHECK(bvh_rotation_order(clip.joints[1].channels) == EulerOrder::kZYX);
  CHECK(clip.first_column(2) == 12);

  Skeleton skeleton;
  REQUIRE(bvh_to_skeleton(clip, 0.01f, skeleton) == Result::ok);
  REQUIRE(skeleton.joint_count() == 3);
  CHECK(skeleton.has_end_site(2));
  check_near(skeleton.end_site_offset(2), Vec3(0, 0.05f, 0));

  Pose pose;
  REQUIRE(bvh_frame_to_pose(clip, 0, 0.01f, pose) == Result::ok);
  std::vector<Transform> world = world_transforms(skeleton, pose);
  check_near(world[0].translation, Vec3(1.0f, 0, 0));
  check_near(world[1].translation, Vec3(1.0f, 0.1f, 0));
  check_near(world[2].translation, Vec3(1.1f, 0.1f, 0));
  check_near(end_site_position(skeleton, 2, world[2]), Vec3(1.1f, 0.15f, 0));

  REQUIRE(bvh_frame_to_pose(clip, 1, 0.01f, pose) == Result::ok);
  world = world_transforms(skeleton, pose);
  // child: Rz90 * (OFFSET (0,10,0) + position (5,0,0)) = (-10, 5, 0) cm.
  check_near(world[1].translation, Vec3(-0.10f, 0.05f, 0));
  // odd: child + Rz90 * Rx90 * (10 + 2, 0, 0) = child + (0, 12, 0) cm.
  check_near(world[2].translation, Vec3(-0.10f, 0.17f, 0));
  // End Site: odd + Rz90 Rx90 Ry90 Rz90 (0,5,0) = odd + (5, 0, 0) cm; the other order for odd
  // (Rz90 Ry90) would give odd + (0, -5, 0).
  check_near(end_site_position(skeleton, 2, world[2]), Vec3(-0.05f, 0.17f, 0));
}

TEST_CASE("joints with fewer than three rotations and with no channels") {
  const std::string text =
      "HIERARCHY\nROOT a\n{\n OFFSET 1 2 3\n CHANNELS 1 Yposition\n JOINT b\n {\n  OFFSET 0 1 0\n"
      "  CHANNELS 1 Xrotation\n  JOINT c\n  {\n   OFFSET 0 1 0\n   CHANNELS 0\n   JOINT d\n   {\n"
      "    OFFSET 0 1 0\n    CHANNELS 2 Zrotation Yrotation\n   }\n  }\n }\n}\n"
      "MOTION\nFrames: 1\nFrame Time: 0.5\n10 90 90 -90\n";
  const BvhReadResult read = read_bvh(text);
  REQUIRE_MESSAGE(read.ok(), error_text(read.error, "partial"));
  CHECK(read.clip.channel_count() == 4);
  CHECK(bvh_rotation_order(read.clip.joints[1].channels) == EulerOrder::kXYZ);
  CHECK(bvh_rotation_order(read.clip.joints[3].channels) == EulerOrder::kZYX);
  Skeleton skeleton;
  REQUIRE(bvh_to_skeleton(read.clip, 1.0f, skeleton) == Result::ok);
  Pose pose;
  REQUIRE(bvh_frame_to_pose(read.clip, 0, 1.0f, pose) == Result::ok);
  check_near(pose.local_translations[0], Vec3(1, 12, 3));
  CHECK(rotation_angle_between(pose.local_rotations[0], Quat::Identity()) < 1e-6f);
  CHECK(rotation_angle_between(pose.local_rotations[2], Quat::Identity()) < 1e-6f);
  const Quat expected_d =
      Quat(Eigen::AngleAxisf(kPi / 2, Vec3::UnitZ())) * Quat(Eigen::AngleAxisf(-kPi / 2, Vec3::UnitY()));
  CHECK(rotation_angle_between(pose.local_rotations[3], expected_d) < 1e-5f);
  const std::vector<Transform> world = world_transforms(skeleton, pose);
  // b rotates +90 about X: c's offset (0,1,0) turns to (0,0,1).
  check_near(world[2].translation, Vec3(1, 13, 4));
}

TEST_CASE("write then read is bit-exact on a random clip") {
  std::mt19937 rng(7);
  std::uniform_int_distribution<int> channel_count(0, 6);
  std::uniform_real_distribution<float> uniform(-400.0f, 400.0f);
  std::uniform_int_distribution<int> exponent(-44, 38);
  BvhClip clip;
  for (int j = 0; j < 40; ++j) {
    BvhJoint joint;
    joint.name = "joint_" + std::to_string(j);
    // A random parent on the chain of the previous joint keeps depth-first order.
    if (j > 0) {
      std::vector<int> chain;
      for (int a = j - 1; a >= 0; a = clip.joints[static_cast<std::size_t>(a)].parent) chain.push_back(a);
      joint.parent = chain[std::uniform_int_distribution<std::size_t>(0, chain.size() - 1)(rng)];
    }
    joint.offset = Vec3(uniform(rng), uniform(rng), uniform(rng));
    std::vector<BvhChannel> all = {BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition,
                                   BvhChannel::kXrotation, BvhChannel::kYrotation, BvhChannel::kZrotation};
    std::shuffle(all.begin(), all.end(), rng);
    all.resize(static_cast<std::size_t>(channel_count(rng)));
    joint.channels = all;
    joint.has_end_site = j % 3 == 0;
    if (joint.has_end_site) joint.end_site_offset = Vec3(uniform(rng), -0.0f, 1e-30f);
    clip.joints.push_back(joint);
  }
  clip.frame_count = 50;
  clip.frame_time_s = 1.0 / 120.0;
  const auto values = static_cast<std::size_t>(clip.frame_count * clip.channel_count());
  for (std::size_t i = 0; i < values; ++i) {
    // Mix plain angles with values across the whole float range, zeros and denormals.
    const float v = uniform(rng);
    switch (i % 5) {
      case 0: clip.motion.push_back(v); break;
      case 1: clip.motion.push_back(std::ldexp(v, exponent(rng))); break;
      case 2: clip.motion.push_back(std::nextafter(v, 1e9f)); break;
      case 3: clip.motion.push_back(i % 2 ? 0.0f : -0.0f); break;
      default: clip.motion.push_back(std::numeric_limits<float>::denorm_min() * static_cast<float>(i % 7)); break;
    }
  }
  REQUIRE_FALSE(check_bvh_clip(clip).has_value());
  std::string text;
  REQUIRE_FALSE(write_bvh(clip, text).has_value());
  CHECK(text.find('\r') == std::string::npos);
  // No exponents: the header's words hold no "e-"/"e+", and the frame lines no 'e' at all.
  CHECK(text.find("e-") == std::string::npos);
  CHECK(text.find("e+") == std::string::npos);
  CHECK(text.find_first_of("eE", text.find("Frame Time:") + 11) == std::string::npos);
  const BvhReadResult read = read_bvh(text);
  REQUIRE_MESSAGE(read.ok(), error_text(read.error, "written"));
  check_same_clip(read.clip, clip);

  // Writing what was read gives the same text.
  std::string again;
  REQUIRE_FALSE(write_bvh(read.clip, again).has_value());
  CHECK(again == text);
}

TEST_CASE("the header and the frames can be written separately, with a fixed-width Frames: field") {
  BvhReadResult base = read_bvh(join(kBaseLines));
  REQUIRE(base.ok());
  BvhClip clip = base.clip;
  std::string text;
  std::size_t field = 0;
  clip.frame_count = 0;
  REQUIRE_FALSE(write_bvh_header(clip, text, 10, &field).has_value());
  CHECK(text.substr(field - 8, 18) == "Frames: " + std::string(9, ' ') + "0");
  write_bvh_frame(base.clip.frame(0), text);
  write_bvh_frame(base.clip.frame(1), text);
  // The count is rewritten in place once the frames are on disk.
  text.replace(field, 10, "         2");
  const BvhReadResult read = read_bvh(text);
  REQUIRE_MESSAGE(read.ok(), error_text(read.error, "streamed"));
  check_same_clip(read.clip, base.clip);
}

TEST_CASE("the writer refuses clips it could not write faithfully") {
  BvhReadResult base = read_bvh(join(kBaseLines));
  REQUIRE(base.ok());
  std::string text;
  BvhClip clip = base.clip;
  clip.joints[1].name = "two words";
  CHECK(write_bvh(clip, text).has_value());
  clip = base.clip;
  clip.motion.pop_back();
  CHECK(write_bvh(clip, text).has_value());
  clip = base.clip;
  clip.motion[3] = std::numeric_limits<float>::quiet_NaN();
  CHECK(write_bvh(clip, text).has_value());
  clip = base.clip;
  clip.frame_time_s = 0.0;
  CHECK(write_bvh(clip, text).has_value());
  clip = base.clip;
  clip.joints[1].parent = 1;
  CHECK(write_bvh(clip, text).has_value());
  CHECK(text.empty());
}

TEST_CASE("Pose -> clip -> text -> clip -> Pose keeps rotations for all six Euler orders") {
  Skeleton skeleton;
  REQUIRE(skeleton.add_joint("pelvis", kNoJoint, Vec3(0, 0.9f, 0)) == Result::ok);
  REQUIRE(skeleton.add_joint("spine", 0, Vec3(0, 0.1f, 0)) == Result::ok);
  REQUIRE(skeleton.add_joint("head", 1, Vec3(0, 0.5f, 0.02f)) == Result::ok);
  REQUIRE(skeleton.add_joint("arm", 1, Vec3(0.2f, 0.4f, 0)) == Result::ok);
  REQUIRE(skeleton.set_end_site(2, Vec3(0, 0.2f, 0)) == Result::ok);
  std::mt19937 rng(11);
  const std::vector<Pose> poses = random_poses(skeleton, 200, rng, 2.0f);
  for (const EulerOrder order : kAllEulerOrders) {
    CAPTURE(euler_order_name(order));
    std::vector<BvhChannelList> layout(static_cast<std::size_t>(skeleton.joint_count()));
    for (std::size_t j = 0; j < layout.size(); ++j) {
      if (j == 0) layout[j] = {BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition};
      for (int i = 0; i < 3; ++i) layout[j].push_back(static_cast<BvhChannel>(3 + euler_axis(order, i)));
    }
    BvhClip clip;
    REQUIRE(bvh_from_poses(skeleton, layout, 0.01f, 1.0 / 60.0, poses, clip) == Result::ok);
    std::string text;
    REQUIRE_FALSE(write_bvh(clip, text).has_value());
    const BvhReadResult read = read_bvh(text);
    REQUIRE_MESSAGE(read.ok(), error_text(read.error, "exported"));
    Skeleton skeleton_back;
    REQUIRE(bvh_to_skeleton(read.clip, 0.01f, skeleton_back) == Result::ok);
    CHECK(skeleton_back.same_structure(skeleton));
    float worst_angle = 0.0f, worst_translation = 0.0f;
    for (int f = 0; f < read.clip.frame_count; ++f) {
      Pose back;
      REQUIRE(bvh_frame_to_pose(read.clip, f, 0.01f, back) == Result::ok);
      const Pose& pose = poses[static_cast<std::size_t>(f)];
      for (std::size_t j = 0; j < static_cast<std::size_t>(skeleton.joint_count()); ++j) {
        worst_angle = std::max(worst_angle, rotation_angle_between(pose.local_rotations[j], back.local_rotations[j]));
        worst_translation =
            std::max(worst_translation, (pose.local_translations[j] - back.local_translations[j]).norm());
      }
    }
    CHECK(worst_angle < 1e-3f);
    CHECK(worst_translation < 1e-5f);
  }
}

TEST_CASE("the board's take writer (sparsecap replay) writes the bytes of tools/bvh's default export, take fields") {
  // The awkward skeleton, translations that are not whole centimetres, an odd frame time.
  const Skeleton skeleton = test::awkward_bvh_skeleton();
  std::mt19937 rng(17);
  const std::vector<Pose> poses = random_poses(skeleton, 50, rng, 3.0f);
  const double frame_time = 4.13 / 247.0;
  BvhClip clip;
  REQUIRE(bvh_from_poses(skeleton, default_bvh_channel_layout(skeleton), kMetresPerCentimetre, frame_time, poses,
                         clip) == Result::ok);
  // The same writer with the take's fixed-width Frames: and Frame Time: fields.
  REQUIRE_FALSE(check_bvh_clip(clip).has_value());
  std::string expected;
  REQUIRE_FALSE(platform::write_bvh_header(clip.joints, clip.frame_count, clip.frame_time_s,
                                           platform::kBvhTakeFieldWidths, expected)
                    .has_value());
  for (int f = 0; f < clip.frame_count; ++f) write_bvh_frame(clip.frame(f), expected);
  std::string unpadded;
  REQUIRE_FALSE(write_bvh(clip, unpadded).has_value());
  CHECK(expected.substr(expected.find("\nMOTION\n")).size() > unpadded.substr(unpadded.find("\nMOTION\n")).size());
  CHECK(expected.substr(0, expected.find("\nMOTION\n")) == unpadded.substr(0, unpadded.find("\nMOTION\n")));

  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("sparsecap-test-take-" + std::to_string(::getpid()) + ".bvh");
  const auto error = platform::write_bvh_take(path, skeleton, frame_time, poses);
  REQUIRE_MESSAGE(!error.has_value(), error_text(error, path.string()));
  std::ifstream in(path, std::ios::binary);
  const std::string written((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  in.close();
  CHECK(written == expected);

  // Refused like the clip export: a value that is not finite, a pose of another skeleton, a
  // frame time not positive; nothing is written.
  std::filesystem::remove(path);
  std::vector<Pose> broken = poses;
  broken[7].local_translations[0].y() = std::numeric_limits<float>::infinity();
  REQUIRE(bvh_from_poses(skeleton, default_bvh_channel_layout(skeleton), kMetresPerCentimetre, frame_time, broken,
                         clip) == Result::ok);
  const auto clip_error = check_bvh_clip(clip);
  REQUIRE(clip_error.has_value());
  const auto take_error = platform::write_bvh_take(path, skeleton, frame_time, broken);
  REQUIRE(take_error.has_value());
  CHECK(take_error->message == clip_error->message);
  broken = poses;
  broken[3].joint_count = 4;
  CHECK(platform::write_bvh_take(path, skeleton, frame_time, broken).has_value());
  CHECK(platform::write_bvh_take(path, skeleton, 0.0, poses).has_value());
  CHECK_FALSE(std::filesystem::exists(path));
}

TEST_CASE("the default export layout and a skeleton not in depth-first order") {
  // Breadth-first: root, two children, then their children.
  Skeleton skeleton;
  REQUIRE(skeleton.add_joint("root", kNoJoint, Vec3(0, 1, 0)) == Result::ok);
  REQUIRE(skeleton.add_joint("left", 0, Vec3(0.1f, 0, 0)) == Result::ok);
  REQUIRE(skeleton.add_joint("right", 0, Vec3(-0.1f, 0, 0)) == Result::ok);
  REQUIRE(skeleton.add_joint("left_end", 1, Vec3(0, -0.5f, 0)) == Result::ok);
  REQUIRE(skeleton.add_joint("right_end", 2, Vec3(0, -0.5f, 0)) == Result::ok);
  const std::vector<BvhChannelList> layout = default_bvh_channel_layout(skeleton);
  REQUIRE(layout.size() == 5);
  CHECK(layout[0] == BvhChannelList{BvhChannel::kXposition, BvhChannel::kYposition, BvhChannel::kZposition,
                                    BvhChannel::kZrotation, BvhChannel::kXrotation, BvhChannel::kYrotation});
  CHECK(layout[3] == BvhChannelList{BvhChannel::kZrotation, BvhChannel::kXrotation, BvhChannel::kYrotation});
  std::mt19937 rng(5);
  Pose pose = Pose::rest(skeleton);
  for (int j = 0; j < 5; ++j) pose.local_rotations[static_cast<std::size_t>(j)] = random_quat(rng);
  BvhClip clip;
  REQUIRE(bvh_from_poses(skeleton, layout, 1.0f, 0.01, std::span<const Pose>(&pose, 1), clip) == Result::ok);
  std::vector<std::string> names;
  for (const BvhJoint& joint : clip.joints) names.push_back(joint.name);
  CHECK(names == std::vector<std::string>{"root", "left", "left_end", "right", "right_end"});
  CHECK(clip.joints[4].parent == 3);
  std::string text;
  REQUIRE_FALSE(write_bvh(clip, text).has_value());
  const BvhReadResult read = read_bvh(text);
  REQUIRE(read.ok());
  Skeleton back_skeleton;
  REQUIRE(bvh_to_skeleton(read.clip, 1.0f, back_skeleton) == Result::ok);
  Pose back;
  REQUIRE(bvh_frame_to_pose(read.clip, 0, 1.0f, back) == Result::ok);
  const std::vector<Transform> world = world_transforms(skeleton, pose);
  const std::vector<Transform> world_back = world_transforms(back_skeleton, back);
  for (int j = 0; j < 5; ++j) {
    const JointIndex b = back_skeleton.find(skeleton.name(static_cast<JointIndex>(j)));
    REQUIRE(b != kNoJoint);
    check_near(world_back[static_cast<std::size_t>(b)].translation, world[static_cast<std::size_t>(j)].translation,
               1e-5f);
  }
}

TEST_CASE("conversion refuses bad arguments") {
  const BvhReadResult base = read_bvh(join(kBaseLines));
  REQUIRE(base.ok());
  Skeleton skeleton;
  Pose pose;
  CHECK(bvh_to_skeleton(base.clip, 0.0f, skeleton) == Result::invalid_argument);
  CHECK(bvh_to_skeleton(BvhClip{}, 1.0f, skeleton) == Result::invalid_argument);
  CHECK(bvh_frame_to_pose(base.clip, 2, 1.0f, pose) == Result::invalid_argument);
  CHECK(bvh_frame_to_pose(base.clip, -1, 1.0f, pose) == Result::invalid_argument);
  CHECK(bvh_values_to_pose(base.clip, std::span<const float>(base.clip.motion).first(8), 1.0f, pose) ==
        Result::invalid_argument);
  BvhClip long_name = base.clip;
  long_name.joints[1].name = std::string(64, 'x');
  CHECK(bvh_to_skeleton(long_name, 1.0f, skeleton) == Result::capacity_exceeded);
  REQUIRE(bvh_to_skeleton(base.clip, 1.0f, skeleton) == Result::ok);
  std::vector<BvhChannelList> layout = default_bvh_channel_layout(skeleton);
  layout[1] = {BvhChannel::kXrotation, BvhChannel::kXrotation};
  BvhClip out;
  CHECK(bvh_from_poses(skeleton, layout, 1.0f, 0.01, {}, out) == Result::invalid_argument);
  layout.pop_back();
  CHECK(bvh_from_poses(skeleton, layout, 1.0f, 0.01, {}, out) == Result::invalid_argument);
}

TEST_CASE("a recording cut by power loss: strict by default, trusted lines on request") {
  std::vector<std::string> lines = kBaseLines;
  lines[16] = "Frames:         5";
  const std::string cut = join(lines) + "1 1 1 1 1 1 1 1 1\n2 2 2 2";  // the last line was cut mid-frame
  const BvhReadResult strict = read_bvh(cut);
  REQUIRE_FALSE(strict.ok());
  CHECK(strict.error->line == 22);
  CHECK(strict.error->message.find("frame 3 is incomplete") != std::string::npos);

  BvhReadOptions trust;
  trust.trust_frame_lines = true;
  const BvhReadResult trusted = read_bvh(cut, trust);
  REQUIRE_MESSAGE(trusted.ok(), error_text(trusted.error, "cut"));
  CHECK(trusted.clip.frame_count == 3);
  CHECK(trusted.clip.motion.size() == 27);
  CHECK(trusted.header_frame_count == 5);
  REQUIRE(trusted.warnings.size() == 2);
  CHECK(trusted.warnings[0].find("line 22") != std::string::npos);

  // A power cut inside a value ("-" of "-2"): the unterminated last line is dropped too.
  const BvhReadResult mid_value = read_bvh(join(lines) + "1 1 1 1 1 1 1 1 1\n2 2 -", trust);
  REQUIRE_MESSAGE(mid_value.ok(), error_text(mid_value.error, "cut mid-value"));
  CHECK(mid_value.clip.frame_count == 3);
  CHECK(mid_value.warnings[0].find("line 22") != std::string::npos);
  CHECK_FALSE(read_bvh(join(lines) + "1 1 1 1 1 1 1 1 1\n2 2 -").ok());
  CHECK_FALSE(
      read_bvh(join(lines) + "1 1 1 1 1 1 1 1 1\n2 2 -\n", trust).ok());  // a whole line with a bad value is not a cut

  // A count never updated (0) with frames after it.
  lines[16] = "Frames: 0";
  const BvhReadResult stale = read_bvh(join(lines), trust);
  REQUIRE(stale.ok());
  CHECK(stale.clip.frame_count == 2);
  CHECK(stale.warnings.size() == 1);
  CHECK_FALSE(read_bvh(join(lines)).ok());

  // A bad value is an error even when trusting the lines.
  lines = replaced(19, "1 2 3 4 x 6 7 8 9");
  CHECK_FALSE(read_bvh(join(lines), trust).ok());
}

TEST_CASE("repair_bvh_take: the count of a cut take becomes its complete lines, in place or through a copy") {
  const std::filesystem::path path =
      std::filesystem::temp_directory_path() / ("sparsecap_repair_" + std::to_string(::getpid()) + ".bvh");
  const auto write = [&](const std::string& text) { std::ofstream(path, std::ios::binary) << text; };
  const auto contents = [&] {
    std::ifstream in(path, std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  };
  std::vector<std::string> lines = kBaseLines;
  // A recorder's take after kill -9 and a power cut: a fixed-width count lagging the lines,
  // an incomplete last line.
  lines[16] = "Frames:          1";
  const std::string complete = join(lines) + "1 1 1 1 1 1 1 1 1\n";
  write(complete + "2 2 2 2");
  BvhRepairReport report;
  REQUIRE_FALSE(repair_bvh_take(path, &report));
  CHECK(report.changed);
  CHECK(report.in_place);
  CHECK(report.header_frame_count == 1);
  CHECK(report.frame_lines == 3);
  CHECK(report.dropped_tail_bytes == 7);
  lines[16] = "Frames:          3";
  CHECK(contents() == join(lines) + "1 1 1 1 1 1 1 1 1\n");
  const BvhReadResult strict = read_bvh(contents());  // any reader now: the count is exact
  REQUIRE_MESSAGE(strict.ok(), error_text(strict.error, "repaired"));
  CHECK(strict.clip.frame_count == 3);
  CHECK(strict.warnings.empty());
  // Again: nothing to do.
  REQUIRE_FALSE(repair_bvh_take(path, &report));
  CHECK_FALSE(report.changed);
  // A count too narrow for the lines (9 -> 10 frames): a copy renamed over the file, CRLF kept.
  lines = kBaseLines;
  lines[16] = "Frames: 9";
  for (int i = 0; i < 8; ++i) lines.push_back("0 0 0 0 0 0 0 0 " + std::to_string(i));
  write(join(lines, "\r\n"));
  REQUIRE_FALSE(repair_bvh_take(path, &report));
  CHECK_FALSE(report.in_place);
  CHECK(report.frame_lines == 10);
  lines[16] = "Frames: 10";
  CHECK(contents() == join(lines, "\r\n"));
  CHECK_FALSE(std::filesystem::exists(path.string() + ".repair-" + std::to_string(::getpid())));
  // Not a BVH file: an error, the file untouched.
  write("MOTION\nFrames: 1\n");
  CHECK(repair_bvh_take(path, &report).has_value());
  CHECK(contents() == "MOTION\nFrames: 1\n");
  std::filesystem::remove(path);
  CHECK(repair_bvh_take(path, &report).has_value());  // missing
}

TEST_CASE("frame options: rate override, dropping the T-pose, skipping leading frames") {
  std::vector<std::string> lines = kBaseLines;
  lines[16] = "Frames: 4";
  lines.push_back("10 10 10 10 10 10 10 10 10");
  lines.push_back("11 11 11 11 11 11 11 11 11");
  const std::string text = join(lines);

  BvhReadOptions options;
  options.fps_override = 60.0;
  BvhReadResult read = read_bvh(text, options);
  REQUIRE(read.ok());
  CHECK(read.clip.frame_time_s == doctest::Approx(1.0 / 60.0));
  CHECK(read.header_frame_time_s == doctest::Approx(0.0333333));
  CHECK(read.clip.frame_count == 4);

  options = {};
  options.drop_first_frame = true;
  read = read_bvh(text, options);
  REQUIRE(read.ok());
  CHECK(read.clip.frame_count == 3);
  CHECK(read.clip.first_file_frame == 1);
  CHECK(read.clip.frame(0)[0] == 9.0f);
  CHECK(read.clip.motion.size() == 27);

  options.skip_leading_frames = 3;
  read = read_bvh(text, options);
  REQUIRE(read.ok());
  CHECK(read.clip.frame_count == 1);
  CHECK(read.clip.first_file_frame == 3);
  CHECK(read.clip.frame(0)[0] == 11.0f);

  options.skip_leading_frames = 10;
  read = read_bvh(text, options);
  REQUIRE(read.ok());
  CHECK(read.clip.frame_count == 0);
  CHECK(read.clip.motion.empty());

  options = {};
  options.fps_override = -1.0;
  read = read_bvh(text, options);
  REQUIRE_FALSE(read.ok());
  CHECK(read.error->line == 0);
}

TEST_CASE("numbers as BVH files write them") {
  const std::string text =
      "HIERARCHY\nROOT a\n{\nOFFSET +1 .5 -2.\nCHANNELS 3 xposition YPOSITION Zposition\n}\n"
      "MOTION\nFrames: 1\nFrame Time: .0083333\n1e-50 -1e-50 1.9097e-14\n";
  const BvhReadResult read = read_bvh(text);
  REQUIRE_MESSAGE(read.ok(), error_text(read.error, "numbers"));
  check_near(read.clip.joints[0].offset, Vec3(1, 0.5f, -2));
  CHECK(read.clip.frame_time_s == 0.0083333);
  CHECK(std::bit_cast<std::uint32_t>(read.clip.motion[0]) == 0u);
  CHECK(std::signbit(read.clip.motion[1]));
  CHECK(read.clip.motion[2] == 1.9097e-14f);
}

TEST_CASE("a missing file is an error on line 0") {
  const BvhReadResult read = read_bvh_file("/nonexistent/sparsecap/none.bvh");
  REQUIRE_FALSE(read.ok());
  CHECK(read.error->line == 0);
  CHECK(read.error->format("none.bvh").rfind("none.bvh: cannot open", 0) == 0);
  CHECK(TextError{12, "bad"}.format("f.bvh") == "f.bvh:12: bad");
}

TEST_CASE("units: guessed from the family, parsed from text") {
  CHECK(guess_metres_per_unit("cmu-hahne/001/01_01.bvh") == kMetresPerCmuUnit);
  CHECK(guess_metres_per_unit("/work/shared/mocap/cmu-hahne/131/131_01.bvh") == kMetresPerCmuUnit);
  CHECK(guess_metres_per_unit("cmu-daz/135/martial_04.bvh") == kMetresPerCentimetre);
  CHECK(guess_metres_per_unit("x/not-cmu-hahne/a.bvh") == kMetresPerCentimetre);
  CHECK(parse_metres_per_unit("cm") == kMetresPerCentimetre);
  CHECK(parse_metres_per_unit("m") == 1.0f);
  CHECK(parse_metres_per_unit("cmu") == kMetresPerCmuUnit);
  CHECK(parse_metres_per_unit("0.0254") == 0.0254f);
  CHECK_FALSE(parse_metres_per_unit("furlong").has_value());
  CHECK_FALSE(parse_metres_per_unit("-1").has_value());
  CHECK_FALSE(parse_metres_per_unit("0").has_value());
}

TEST_CASE("clips.tsv: columns by name, values checked, errors on the right line") {
  const std::string header = "frames\tpath\troot\tjoints\ttrue_fps\theader_fps\tframe0_is_tpose\tnotes\n";
  const std::string good = header + "760\tcmu-daz/014/14_04.bvh\thip\t43\t120\t120\tyes\tx\r\n\n" +
                           "203\tcmu-daz/088/88_01.bvh\thip\t43\t60\t120\tno\t\n";
  const ClipManifestResult read = parse_clip_manifest(good, "/data/mocap");
  REQUIRE_MESSAGE(read.ok(), error_text(read.error, "clips.tsv"));
  REQUIRE(read.manifest.clips.size() == 2);
  const ClipManifestEntry& salsa = read.manifest.clips[1];
  CHECK(salsa.path == "cmu-daz/088/88_01.bvh");
  CHECK(salsa.file == std::filesystem::path("/data/mocap/cmu-daz/088/88_01.bvh"));
  CHECK(salsa.frames == 203);
  CHECK(salsa.true_fps == 60.0);
  CHECK(salsa.header_fps == 120.0);
  CHECK_FALSE(salsa.frame0_is_tpose);
  CHECK(salsa.line == 4);
  CHECK(salsa.family() == "cmu-daz");
  CHECK(salsa.read_options().fps_override == 60.0);
  CHECK(read.manifest.clips[0].read_options().drop_first_frame);
  CHECK(read.manifest.find("cmu-daz/014/14_04.bvh") == &read.manifest.clips[0]);
  CHECK(read.manifest.find("nope") == nullptr);

  struct Bad {
    std::string text;
    int line;
    const char* message;
  };
  const std::vector<Bad> bad = {
      {"", 1, "expected a header line"},
      {"path\tframes\n", 1, "expected a column named header_fps"},
      {header + "760\ta.bvh\thip\t43\t120\t120\tmaybe\tx\n", 2,
       "column frame0_is_tpose: expected yes or no, found 'maybe'"},
      {header + "lots\ta.bvh\thip\t43\t120\t120\tyes\tx\n", 2, "column frames: expected a whole number"},
      {header + "760\ta.bvh\thip\t43\t0\t120\tyes\tx\n", 2, "column true_fps: expected a positive number"},
      {header + "760\ta.bvh\thip\t400\t120\t120\tyes\tx\n", 2, "column joints: expected a whole number from 1 to 128"},
      {header + "760\ta.bvh\thip\t43\t120\t120\tyes\n", 2, "expected 8 tab-separated fields"},
      {header + "760\ta.bvh\thip\t43\t120\t120\tyes\tx\n760\ta.bvh\thip\t43\t120\t120\tyes\tx\n", 3, "duplicate path"},
      {header + "760\t\thip\t43\t120\t120\tyes\tx\n", 2, "column path"},
      {"path\tpath\n", 1, "appears twice"},
  };
  for (const Bad& b : bad) {
    const std::string expected = b.message;
    CAPTURE(expected);
    const ClipManifestResult r = parse_clip_manifest(b.text, ".");
    REQUIRE_FALSE(r.ok());
    CHECK(r.error->line == b.line);
    CAPTURE(r.error->message);
    CHECK(r.error->message.find(b.message) != std::string::npos);
  }
}

// ---- ASF/AMC (tools/asf_amc.h) -----------------------------------------------------------

namespace {

const std::vector<std::string> kAsfLines = {
    "# a hand-written skeleton",   // 1
    ":version 1.10",               // 2
    ":name test",                  // 3
    ":units",                      // 4
    "  mass 1.0",                  // 5
    "  length 0.5",                // 6
    "  angle deg",                 // 7
    ":documentation",              // 8
    "   free text: begin end",     // 9
    ":root",                       // 10
    "   order TX TY TZ RX RY RZ",  // 11
    "   axis XYZ",                 // 12
    "   position 0 0 0",           // 13
    "   orientation 0 0 0",        // 14
    ":bonedata",                   // 15
    "  begin",                     // 16
    "     id 1",                   // 17
    "     name spine",             // 18
    "     direction 0 1 0",        // 19
    "     length 2",               // 20
    "     axis 0 0 0 XYZ",         // 21
    "    dof rx ry rz",            // 22
    "    limits (-10.0 10.0)",     // 23
    "           (-10.0 10.0)",     // 24
    "           (-10.0 10.0)",     // 25
    "  end",                       // 26
    "  begin",                     // 27
    "     id 2",                   // 28
    "     name arm",               // 29
    "     direction 1 0 0",        // 30
    "     length 3",               // 31
    "     axis 0 0 90 XYZ",        // 32
    "    dof rx",                  // 33
    "  end",                       // 34
    "  begin",                     // 35
    "     id 3",                   // 36
    "     name hip",               // 37
    "     direction 0 -2 0",       // 38 (not unit: normalised)
    "     length 1",               // 39
    "     axis 0 0 0 XYZ",         // 40
    "  end",                       // 41
    ":hierarchy",                  // 42
    "  begin",                     // 43
    "    root spine hip",          // 44
    "    spine arm",               // 45
    "  end",                       // 46
};

const std::vector<std::string> kAmcLines = {
    "#!OML:ASF test.asf",  // 1
    ":FULLY-SPECIFIED",    // 2
    ":DEGREES",            // 3
    "1",                   // 4
    "root 1 2 3 0 0 0",    // 5
    "spine 0 0 0",         // 6
    "arm 90",              // 7
    "2",                   // 8
    "root 1 2 3 0 0 90",   // 9
    "arm 0",               // 10
    "spine 0 0 0",         // 11
};

std::string join_lines(const std::vector<std::string>& lines, const char* ending = "\r\n") {
  std::string text;
  for (const std::string& line : lines) text += line + ending;
  return text;
}

Vec3 world_point(const Skeleton& skeleton, const Pose& pose, std::string_view joint, bool end_site) {
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  const ForwardKinematicsJob fk{&skeleton, &pose, world};
  REQUIRE(fk.run() == Result::ok);
  const JointIndex j = skeleton.find(joint);
  REQUIRE(j != kNoJoint);
  const Transform& t = world[static_cast<std::size_t>(j)];
  return end_site ? Vec3(t.translation + t.rotation * skeleton.end_site_offset(j)) : t.translation;
}

}  // namespace

TEST_CASE("ASF/AMC: joints at their bones' starts, rotations C M C^-1, CMU's length unit") {
  const AsfAmcReadResult r = read_asf_amc(join_lines(kAsfLines), join_lines(kAmcLines));
  REQUIRE_MESSAGE(r.ok(), error_text(r.error, r.error_in_amc ? "test.amc" : "test.asf"));
  CHECK(r.metres_per_unit == doctest::Approx(0.0254 / 0.5));
  const BvhClip& clip = r.clip;
  REQUIRE(clip.joints.size() == 4);  // root, then depth-first: spine, arm, hip
  CHECK(clip.joints[0].name == "root");
  CHECK(clip.joints[1].name == "spine");
  CHECK(clip.joints[2].name == "arm");
  CHECK(clip.joints[3].name == "hip");
  CHECK(clip.joints[2].parent == 1);
  CHECK(clip.joints[3].parent == 0);
  CHECK((clip.joints[2].offset - Vec3(0, 2, 0)).norm() < 1e-6f);  // the spine bone's vector
  CHECK(clip.joints[3].offset.norm() == 0.0f);                    // under the root: at the root
  CHECK_FALSE(clip.joints[1].has_end_site);
  CHECK((clip.joints[2].end_site_offset - Vec3(3, 0, 0)).norm() < 1e-6f);
  CHECK((clip.joints[3].end_site_offset - Vec3(0, -1, 0)).norm() < 1e-6f);  // direction normalised
  CHECK(clip.joints[3].channels.empty());                                   // no dof: no channels
  CHECK(clip.frame_count == 2);
  CHECK(clip.frame_time_s == doctest::Approx(1.0 / 120.0));
  Skeleton skeleton;
  REQUIRE(bvh_to_skeleton(clip, 1.0f, skeleton) == Result::ok);
  Pose pose;
  // Frame 1: the arm's axis is Rz(90), so its rx 90 turns it about world +Y: the tip at -Z.
  REQUIRE(bvh_frame_to_pose(clip, 0, 1.0f, pose) == Result::ok);
  CHECK((world_point(skeleton, pose, "arm", false) - Vec3(1, 4, 3)).norm() < 1e-5f);
  CHECK((world_point(skeleton, pose, "arm", true) - Vec3(1, 4, 0)).norm() < 1e-5f);
  CHECK((world_point(skeleton, pose, "hip", true) - Vec3(1, 1, 3)).norm() < 1e-5f);
  // Frame 2: the root turned 90 degrees about Z (bones listed in another order).
  REQUIRE(bvh_frame_to_pose(clip, 1, 1.0f, pose) == Result::ok);
  CHECK((world_point(skeleton, pose, "arm", false) - Vec3(-1, 2, 3)).norm() < 1e-5f);
  CHECK((world_point(skeleton, pose, "arm", true) - Vec3(-1, 5, 3)).norm() < 1e-5f);
  CHECK((world_point(skeleton, pose, "hip", true) - Vec3(2, 2, 3)).norm() < 1e-5f);
  // Radians, by the AMC's keyword or the ASF's unit; and the rate option.
  std::vector<std::string> radians = kAmcLines;
  radians[2] = ":RADIANS";
  radians[6] = "arm 1.5707963";
  AsfAmcReadOptions at_60;
  at_60.fps = 60.0;
  const AsfAmcReadResult r2 = read_asf_amc(join_lines(kAsfLines, "\n"), join_lines(radians, "\n"), at_60);
  REQUIRE(r2.ok());
  CHECK(r2.clip.frame_time_s == doctest::Approx(1.0 / 60.0));
  REQUIRE(bvh_frame_to_pose(r2.clip, 0, 1.0f, pose) == Result::ok);
  CHECK((world_point(skeleton, pose, "arm", true) - Vec3(1, 4, 0)).norm() < 1e-5f);
}

TEST_CASE("ASF/AMC: broken files are rejected on the right line of the right file") {
  struct Broken {
    bool amc;
    int line;  // 1-based line to replace (0: none)
    std::string text;
    bool remove;
    int error_line;
    std::string needle;
  };
  const std::vector<Broken> cases = {
      {false, 2, "HIERARCHY", false, 2, "not an ASF skeleton"},
      {false, 6, "  length 0", false, 6, "length unit must be positive"},
      {false, 7, "  angle grad", false, 7, "deg or rad"},
      {false, 15, ":bones", false, 15, "unknown ASF section"},
      {false, 19, "     direction 0 1", false, 19, "three numbers"},
      {false, 20, "     length nan", false, 20, "finite number"},
      {false, 20, "     length -1", false, 20, "negative"},
      {false, 22, "    dof rx tx", false, 22, "translation dof"},
      {false, 22, "    dof rx rx", false, 22, "listed twice"},
      {false, 22, "    dof l", false, 22, "length dof"},
      {false, 22, "    dof rw", false, 22, "expected a dof"},
      {false, 29, "     name spine", false, 27, "used twice"},
      {false, 29, "     name root", false, 27, "used twice"},
      {false, 32, "     axis 0 0 90 XXY", false, 32, "order such as XYZ"},
      {false, 31, "     colour red", false, 31, "unknown bone field"},
      {false, 30, "", true, 27, "needs a name, a direction"},
      {false, 45, "    spine leg", false, 45, "unknown bone 'leg'"},
      {false, 45, "    arm spine", false, 45, "parent twice"},
      {false, 45, "", true, 27, "not reached from the root"},
      {false, 46, "", true, 0, "begin ... end"},
      {true, 2, "HIERARCHY", false, 2, "not an AMC motion"},
      {true, 2, ":SEMI-SPECIFIED", false, 2, "unknown AMC keyword"},
      {true, 4, "root 1 2 3 0 0 0", false, 4, "not an AMC motion"},
      {true, 7, "arm 90 1", false, 7, "1 dofs, found 2 values"},
      {true, 5, "root 1 2 3 0 0 inf", false, 5, "finite number"},
      {true, 7, "nose 1", false, 7, "unknown bone 'nose'"},
      {true, 8, "3", false, 8, "does not follow"},
      {true, 4, "9223372036854775807", false, 8, "does not follow"},
      {true, 4, "-5", false, 8, "does not follow"},
      {true, 6, "", true, 7, "frame 1 lacks bone 'spine'"},
      {true, 10, "arm 0\nspine 0 0 0", false, 12, "given twice"},
      {true, 10, "", true, 10, "frame 2 lacks bone 'arm'"},
  };
  for (const Broken& b : cases) {
    CAPTURE(b.amc);
    CAPTURE(b.line);
    CAPTURE(b.text);
    std::vector<std::string> asf = kAsfLines, amc = kAmcLines;
    std::vector<std::string>& edited = b.amc ? amc : asf;
    if (b.remove) {
      edited.erase(edited.begin() + (b.line - 1));
    } else {
      edited[static_cast<std::size_t>(b.line - 1)] = b.text;
    }
    for (const char* ending : {"\n", "\r\n"}) {
      const AsfAmcReadResult r = read_asf_amc(join_lines(asf, ending), join_lines(amc, ending));
      REQUIRE_FALSE(r.ok());
      CHECK(r.error_in_amc == b.amc);
      CHECK(r.error->line == b.error_line);
      CHECK_MESSAGE(r.error->message.find(b.needle) != std::string::npos, r.error->message);
      CHECK(r.clip.joints.empty());
    }
  }
  // No frame at all, and empty files.
  const AsfAmcReadResult empty_amc = read_asf_amc(join_lines(kAsfLines), ":FULLY-SPECIFIED\n");
  REQUIRE_FALSE(empty_amc.ok());
  CHECK(empty_amc.error->message.find("no frame") != std::string::npos);
  CHECK_FALSE(read_asf_amc("", join_lines(kAmcLines)).ok());
  // A BVH handed over as the skeleton says what it is not.
  const AsfAmcReadResult bvh = read_asf_amc("HIERARCHY\nROOT a\n", join_lines(kAmcLines));
  REQUIRE_FALSE(bvh.ok());
  CHECK(bvh.error->format("a.asf") ==
        "a.asf:1: not an ASF skeleton: expected a ':' keyword such as ':version', found "
        "'HIERARCHY'");
  AsfAmcReadOptions bad_rate;
  bad_rate.fps = -1.0;
  CHECK_FALSE(read_asf_amc(join_lines(kAsfLines), join_lines(kAmcLines), bad_rate).ok());
}

TEST_CASE("ASF/AMC files: type and size checked before reading, the ASF found by CMU's naming") {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("sparsecap-asf-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir / "folder.amc");
  std::ofstream(dir / "07.asf", std::ios::binary) << join_lines(kAsfLines);
  std::ofstream(dir / "07_02.AMC", std::ios::binary) << join_lines(kAmcLines);
  CHECK(is_amc_path(dir / "07_02.AMC"));
  CHECK(is_asf_path(dir / "07.asf"));
  CHECK_FALSE(is_amc_path(dir / "07.asf"));
  const std::optional<std::filesystem::path> asf = find_asf_for_amc(dir / "07_02.AMC");
  REQUIRE(asf.has_value());
  CHECK(*asf == dir / "07.asf");
  const AsfAmcReadResult read = read_asf_amc_files(*asf, dir / "07_02.AMC");
  CHECK(read.ok());
  // A folder is refused unread, as the BVH reader refuses it.
  const AsfAmcReadResult folder = read_asf_amc_files(*asf, dir / "folder.amc");
  REQUIRE_FALSE(folder.ok());
  CHECK(folder.error_in_amc);
  CHECK(folder.error->line == 0);
  CHECK_FALSE(read_asf_amc_files(dir / "missing.asf", dir / "07_02.AMC").ok());
  // Two skeletons and no CMU name: which one is not guessed.
  std::ofstream(dir / "other.asf", std::ios::binary) << join_lines(kAsfLines);
  std::ofstream(dir / "take.amc", std::ios::binary) << join_lines(kAmcLines);
  CHECK_FALSE(find_asf_for_amc(dir / "take.amc").has_value());
  std::filesystem::remove_all(dir);
}
