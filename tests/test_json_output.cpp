// The tools' JSON files (tools/json json_rows.h through nlohmann/json): eval --json and the frame
// bench's rows parse as JSON whatever the numbers and names hold; a number that is not finite is
// null (the bench wrote `nan`, which no JSON reader accepts); keys stay in the writer's order;
// the eval figures keep their six significant digits.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "sparsecap/bench/frame_bench.h"
#include "sparsecap/eval/report.h"
#include "sparsecap/tools/json_rows.h"

using namespace sparsecap;

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

TEST_CASE("eval --json: not-finite figures are null, names escaped, six significant digits, keys in order") {
  std::vector<eval::EvalRow> rows(2);
  rows[0].method = "ik";
  rows[0].test = "A";
  rows[0].clip = "cmu-daz/135/\"odd\"\\name\x01\xff.bvh";  // a quote, a backslash, a control byte, bad UTF-8
  rows[0].metrics.mpjpe_cm = 1.23456789;
  rows[0].metrics.rot_deg = kNaN;
  rows[0].metrics.jitter = kInf;
  rows[0].metrics.jitter_gt = -kInf;
  rows[0].metrics.corrupt_frames = 3;
  rows[0].time_p50_us = 7.4229999;
  rows[1].method = "krr";
  rows[1].clip = "all";
  const std::string text = eval::rows_to_json(rows);
  INFO(text);
  const nlohmann::json parsed = nlohmann::json::parse(text);  // throws (fails the test) on invalid JSON
  REQUIRE(parsed.is_array());
  REQUIRE(parsed.size() == 2);
  const nlohmann::json& row = parsed[0];
  CHECK(row["method"] == "ik");
  CHECK(row["mpjpe_cm"].get<double>() == 1.23457);
  CHECK(row["rot_deg"].is_null());
  CHECK(row["jitter"].is_null());
  CHECK(row["jitter_gt"].is_null());
  CHECK(row["corrupt_frames"] == 3);
  CHECK(row["time_p50_us"].get<double>() == 7.423);
  CHECK(row["clip"].get<std::string>().find("\"odd\"\\name\x01") != std::string::npos);
  CHECK(parsed[1]["clip"] == "all");
  // The writer's key order, one row per line.
  CHECK(text.rfind("[\n  {\"method\":\"ik\",\"sensors\":5,\"test\":\"A\",\"clip\":", 0) == 0);
  CHECK(text.find("\"time_p99_us\":0.0}\n]\n") != std::string::npos);
}

TEST_CASE("the frame bench's JSON: a NaN time is null, not the invalid nan; unmeasured instructions null") {
  std::vector<bench::StageRow> rows(2);
  rows[0].stage = "frame";
  rows[0].method = "blend \"fast\"";
  rows[0].db_poses = 1000;
  rows[0].k = 8;
  rows[0].p50_us = kNaN;  // no sample measured
  rows[0].p99_us = 12.3456789;
  rows[0].max_us = kInf;
  rows[1].stage = "knn";
  rows[1].instructions = 123456.0;
  const std::string text = bench::stage_rows_to_json(rows);
  INFO(text);
  CHECK(text.find("nan") == std::string::npos);
  CHECK(text.find("inf") == std::string::npos);
  const nlohmann::json parsed = nlohmann::json::parse(text);
  REQUIRE(parsed.size() == 2);
  CHECK(parsed[0]["p50_us"].is_null());
  CHECK(parsed[0]["max_us"].is_null());
  CHECK(parsed[0]["p99_us"].get<double>() == 12.3457);
  CHECK(parsed[0]["instructions"].is_null());
  CHECK(parsed[0]["method"] == "blend \"fast\"");
  CHECK(parsed[1]["instructions"].get<double>() == 123456.0);
}

TEST_CASE("json_rows_text and json_rounded") {
  CHECK(tools::json_rows_text({}) == "[\n]\n");
  CHECK(tools::json_rounded(2414.5412, 6) == 2414.54);
  CHECK(tools::json_rounded(-0.04000001, 6) == -0.04);
  CHECK(std::isnan(tools::json_rounded(kNaN, 6)));
  tools::JsonRow row;
  row["b"] = 1;
  row["a"] = kNaN;
  CHECK(tools::json_rows_text({row}) == "[\n  {\"b\":1,\"a\":null}\n]\n");
}
