#include "sparsecap/live/run_config.h"

#include <algorithm>
#include <cmath>
#include <string_view>

#include <toml++/toml.h>

#include "sparsecap/core/reconstructor.h"
#include "sparsecap/platform/text_file.h"

namespace sparsecap::live {
namespace {

constexpr int kBauds[] = {9600, 19200, 38400, 57600, 115200};

/// Unity's HumanBodyBones names (without LastBone).
constexpr std::string_view kHumanBodyBones[] = {"Hips",
                                                "LeftUpperLeg",
                                                "RightUpperLeg",
                                                "LeftLowerLeg",
                                                "RightLowerLeg",
                                                "LeftFoot",
                                                "RightFoot",
                                                "Spine",
                                                "Chest",
                                                "UpperChest",
                                                "Neck",
                                                "Head",
                                                "LeftShoulder",
                                                "RightShoulder",
                                                "LeftUpperArm",
                                                "RightUpperArm",
                                                "LeftLowerArm",
                                                "RightLowerArm",
                                                "LeftHand",
                                                "RightHand",
                                                "LeftToes",
                                                "RightToes",
                                                "LeftEye",
                                                "RightEye",
                                                "Jaw",
                                                "LeftThumbProximal",
                                                "LeftThumbIntermediate",
                                                "LeftThumbDistal",
                                                "LeftIndexProximal",
                                                "LeftIndexIntermediate",
                                                "LeftIndexDistal",
                                                "LeftMiddleProximal",
                                                "LeftMiddleIntermediate",
                                                "LeftMiddleDistal",
                                                "LeftRingProximal",
                                                "LeftRingIntermediate",
                                                "LeftRingDistal",
                                                "LeftLittleProximal",
                                                "LeftLittleIntermediate",
                                                "LeftLittleDistal",
                                                "RightThumbProximal",
                                                "RightThumbIntermediate",
                                                "RightThumbDistal",
                                                "RightIndexProximal",
                                                "RightIndexIntermediate",
                                                "RightIndexDistal",
                                                "RightMiddleProximal",
                                                "RightMiddleIntermediate",
                                                "RightMiddleDistal",
                                                "RightRingProximal",
                                                "RightRingIntermediate",
                                                "RightRingDistal",
                                                "RightLittleProximal",
                                                "RightLittleIntermediate",
                                                "RightLittleDistal"};

/// The check of each string setting, shared by the file reader (which adds FILE:LINE) and
/// check_run_config (command-line values): "" when fine, else what is wrong.
std::string check_baud(int baud) {
  if (std::find(std::begin(kBauds), std::end(kBauds), baud) != std::end(kBauds)) return "";
  return "baud " + std::to_string(baud) + " is not an IS-900 rate (9600, 19200, 38400, 57600, 115200)";
}
std::string check_stations(const std::string& text) {
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = std::min(text.find(',', start), text.size());
    const char c = comma - start == 1 ? text[start] : '\0';
    if (!((c >= '1' && c <= '9') || (c >= 'A' && c <= 'C'))) {
      return "stations '" + text + "': give one IS-900 station character (1-9, A-C) per sensor, comma-separated";
    }
    start = comma + 1;
  }
  return "";
}
std::string check_transport(const std::string& transport) {
  if (transport == "auto" || transport == "termios" || transport == "libserialport") return "";
  return "transport must be auto, termios or libserialport, not '" + transport + "'";
}
std::string check_method(const std::string& method) {
  ReconstructionMethod m{};
  if (method == "auto" || parse_method(method.c_str(), &m)) return "";
  return "unknown method '" + method + "' (auto, ik, nn, blend, linear, kcca, kcca-global, krr)";
}
std::string check_vmc_target(const std::string& target) {
  std::string host;
  int port = 0;
  if (target.empty() || parse_host_port(target, &host, &port)) return "";
  return "the VMC target '" + target + "' is not HOST:PORT with PORT in 1..65535";
}

/// Reads one section's keys into the config; the first problem becomes the returned message.
class ConfigReader {
 public:
  ConfigReader(const std::string& path, RunConfig* config) : path_(path), config_(config) {}

  std::string read(const toml::table& root) {
    for (auto&& [key, node] : root) {
      const std::string_view name = key.str();
      if (name == "db") {
        string_value(key, node, &config_->db);
        if (error_.empty() && config_->db.empty()) fail(key, "'db' must not be empty");
      } else if (const toml::table* section = node.as_table()) {
        read_section(name, key, *section);
      } else {
        fail(key, "unknown key '" + std::string(name) + "'");
      }
      if (!error_.empty()) break;
    }
    return error_;
  }

 private:
  void read_section(std::string_view section, const toml::key& section_key, const toml::table& table) {
    for (auto&& [key, node] : table) {
      if (!error_.empty()) return;
      const std::string name(key.str());
      if (section == "tracker") {
        if (name == "port") {
          string_value(key, node, &config_->port);
          if (error_.empty() && config_->port.empty()) fail(key, "'port' must not be empty");
        } else if (name == "baud") {
          int_value(key, node, 1, 4000000, &config_->baud);
          checked(key, check_baud(config_->baud));
        } else if (name == "stations") {
          string_value(key, node, &config_->stations);
          checked(key, check_stations(config_->stations));
        } else if (name == "transport") {
          string_value(key, node, &config_->transport);
          checked(key, check_transport(config_->transport));
        } else {
          unknown(key, section);
        }
      } else if (section == "reconstruction") {
        if (name == "method") {
          string_value(key, node, &config_->method);
          checked(key, check_method(config_->method));
        } else if (name == "k")
          int_value(key, node, 1, 32, &config_->k);
        else if (name == "temporal_filter")
          bool_value(key, node, &config_->temporal_filter);
        else if (name == "ik")
          bool_value(key, node, &config_->ik);
        else if (name == "input_filter")
          bool_value(key, node, &config_->input_filter);
        else if (name == "mark")
          mark_value(key, node);
        else
          unknown(key, section);
      } else if (section == "calibration") {
        if (name == "countdown_s")
          double_value(key, node, 0.0, 60.0, &config_->calibration_countdown_s);
        else if (name == "control")
          string_value(key, node, &config_->control);
        else
          unknown(key, section);
      } else if (section == "vmc") {
        if (name == "target") {
          string_value(key, node, &config_->vmc);
          if (error_.empty() && config_->vmc.empty())
            fail(key, "'target' must not be empty (leave it out for no streaming)");
          checked(key, check_vmc_target(config_->vmc));
        } else if (name == "bones") {
          bones_value(key, node);
        } else
          unknown(key, section);
      } else if (section == "record") {
        if (name == "path")
          string_value(key, node, &config_->record);
        else if (name == "sync_s")
          double_value(key, node, 0.01, 60.0, &config_->record_sync_s);
        else
          unknown(key, section);
      } else if (section == "run") {
        if (name == "seconds")
          double_value(key, node, 0.0, 1e9, &config_->seconds);
        else if (name == "status")
          status_value(key, node);
        else if (name == "http")
          string_value(key, node, &config_->http);
        else if (name == "http_token_file")
          string_value(key, node, &config_->http_token_file);
        else
          unknown(key, section);
      } else if (section == "board") {
        if (name == "lock_memory")
          bool_value(key, node, &config_->lock_memory);
        else if (name == "sched_fifo")
          int_value(key, node, 0, 99, &config_->sched_fifo);
        else if (name == "cpu")
          int_value(key, node, -1, 1023, &config_->cpu);
        else
          unknown(key, section);
      } else {
        fail(section_key, "unknown section [" + std::string(section) +
                              "] (tracker, reconstruction, calibration, vmc, record, run, board)");
      }
    }
  }

  void fail(const toml::key& key, const std::string& what) {
    if (error_.empty()) error_ = path_ + ":" + std::to_string(key.source().begin.line) + ": " + what;
  }
  void checked(const toml::key& key, const std::string& why) {
    if (error_.empty() && !why.empty()) fail(key, why);
  }
  void unknown(const toml::key& key, std::string_view section) {
    fail(key, "unknown key '" + std::string(key.str()) + "' in [" + std::string(section) + "]");
  }
  void string_value(const toml::key& key, const toml::node& node, std::string* out) {
    if (const auto v = node.value<std::string>(); v && node.is_string())
      *out = *v;
    else
      fail(key, "'" + std::string(key.str()) + "' must be a string");
  }
  void bool_value(const toml::key& key, const toml::node& node, bool* out) {
    if (node.is_boolean())
      *out = *node.value<bool>();
    else
      fail(key, "'" + std::string(key.str()) + "' must be true or false");
  }
  void int_value(const toml::key& key, const toml::node& node, long long lo, long long hi, int* out) {
    const auto v = node.is_integer() ? node.value<long long>() : std::nullopt;
    if (v && *v >= lo && *v <= hi)
      *out = static_cast<int>(*v);
    else
      fail(key, "'" + std::string(key.str()) + "' must be an integer in [" + std::to_string(lo) + ", " +
                    std::to_string(hi) + "]");
  }
  void double_value(const toml::key& key, const toml::node& node, double lo, double hi, double* out) {
    const auto v = node.is_number() ? node.value<double>() : std::nullopt;
    if (v && std::isfinite(*v) && *v >= lo && *v <= hi)
      *out = *v;
    else
      fail(key, "'" + std::string(key.str()) + "' must be a number in [" + std::to_string(lo) + ", " +
                    std::to_string(hi) + "]");
  }
  void status_value(const toml::key& key, const toml::node& node) {
    const auto v = node.value<std::string>();
    if (v && *v == "auto")
      config_->status = StatusMode::automatic;
    else if (v && *v == "on")
      config_->status = StatusMode::always;
    else if (v && *v == "off")
      config_->status = StatusMode::never;
    else
      fail(key, "'status' must be \"auto\", \"on\" or \"off\"");
  }
  void mark_value(const toml::key& key, const toml::node& node) {
    const toml::array* array = node.as_array();
    std::vector<float> mark;
    if (array != nullptr) {
      for (const toml::node& element : *array) {
        const auto v = element.is_number() ? element.value<double>() : std::nullopt;
        if (!v || !std::isfinite(*v)) {
          mark.clear();
          break;
        }
        mark.push_back(static_cast<float>(*v));
      }
    }
    if (mark.size() != 4 && mark.size() != 5)
      fail(key, "'mark' must be [YAW_DEG, X, Y, Z] or [YAW_DEG, X, Y, Z, SCALE]");
    else if (const std::string why = check_mark(mark); !why.empty())
      fail(key, why);
    else
      config_->mark = mark;
  }
  void bones_value(const toml::key& key, const toml::node& node) {
    const toml::table* table = node.as_table();
    if (table == nullptr) return fail(key, "'bones' must be a table of joint = \"HumanBodyBone\"");
    for (auto&& [joint, bone] : *table) {
      const auto v = bone.value<std::string>();
      if (!v || !bone.is_string())
        return fail(joint, "bone of joint '" + std::string(joint.str()) + "' must be a string");
      if (!v->empty() &&
          std::find(std::begin(kHumanBodyBones), std::end(kHumanBodyBones), *v) == std::end(kHumanBodyBones)) {
        return fail(
            joint,
            "'" + *v + "' is not a Unity HumanBodyBones name (Hips, Spine, LeftUpperArm, ...; \"\" drops the joint)");
      }
      config_->vmc_bones.emplace_back(std::string(joint.str()), *v);
      config_->vmc_bone_sources.push_back(path_ + ":" + std::to_string(joint.source().begin.line));
    }
  }

  const std::string& path_;
  RunConfig* config_;
  std::string error_;
};

}  // namespace

std::string load_run_config(const std::string& path, RunConfig* config) {
  // The shared input check: a regular file of at most 1 MiB (a folder, /dev/zero or a FIFO
  // would otherwise read as an empty table, or hang).
  std::string text;
  if (const auto e = platform::read_text_file(path, text, platform::kMaxConfigFileBytes)) return e->format(path);
  return parse_run_config(text, path, config);
}

std::string parse_run_config(std::string_view text, const std::string& path, RunConfig* config) {
  toml::table root;
  try {
    root = toml::parse(text, std::string_view(path));
  } catch (const toml::parse_error& e) {
    return path + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description());
  }
  return ConfigReader(path, config).read(root);
}

std::string check_mark(const std::vector<float>& mark) {
  if (mark.empty()) return "";
  if (mark.size() != 4 && mark.size() != 5) return "the mark takes YAW_DEG,X,Y,Z[,SCALE]";
  for (const float v : mark) {
    if (!std::isfinite(v)) return "the mark's values must be finite numbers";
  }
  if (mark.size() == 5 && !(mark[4] > 0.0f)) return "the mark's SCALE must be positive";
  return "";
}

bool parse_host_port(const std::string& text, std::string* out_host, int* out_port) {
  const std::size_t colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 >= text.size()) return false;
  int port = 0;
  for (std::size_t i = colon + 1; i < text.size(); ++i) {
    if (text[i] < '0' || text[i] > '9' || port > 65535) return false;
    port = port * 10 + (text[i] - '0');
  }
  if (port < 1 || port > 65535) return false;
  *out_host = text.substr(0, colon);
  *out_port = port;
  return true;
}

std::string check_run_config(const RunConfig& config) {
  if (config.db.empty()) return "no database: --db BLOB or db = \"...\" in the config file";
  if (config.port.empty()) return "no tracker port: --port DEV or [tracker] port = \"...\"";
  for (const std::string& why :
       {check_vmc_target(config.vmc), check_transport(config.transport), check_baud(config.baud),
        check_stations(config.stations), check_method(config.method), check_mark(config.mark)}) {
    if (!why.empty()) return why;
  }
  std::string host;
  int port = 0;
  if (!config.control.empty() && config.control != "off" && !parse_host_port(config.control, &host, &port)) {
    return "the control port '" + config.control + "' is not HOST:PORT or off";
  }
  if (!(config.calibration_countdown_s >= 0.0 && config.calibration_countdown_s <= 60.0)) {
    return "the calibration countdown must lie in [0, 60] seconds";
  }
  return "";
}

}  // namespace sparsecap::live
