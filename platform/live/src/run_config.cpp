#include "sparsecap/live/run_config.h"

#include <cmath>
#include <string_view>

#include <toml++/toml.h>

namespace sparsecap::live {
namespace {

/// Reads one section's keys into the config; the first problem becomes the returned message.
class ConfigReader {
 public:
  ConfigReader(const std::string& path, RunConfig* config) : path_(path), config_(config) {}

  std::string read(const toml::table& root) {
    for (auto&& [key, node] : root) {
      const std::string_view name = key.str();
      if (name == "db") {
        string_value(key, node, &config_->db);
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
        if (name == "port") string_value(key, node, &config_->port);
        else if (name == "baud") int_value(key, node, 1, 4000000, &config_->baud);
        else if (name == "stations") string_value(key, node, &config_->stations);
        else if (name == "transport") string_value(key, node, &config_->transport);
        else unknown(key, section);
      } else if (section == "reconstruction") {
        if (name == "method") string_value(key, node, &config_->method);
        else if (name == "k") int_value(key, node, 1, 32, &config_->k);
        else if (name == "temporal_filter") bool_value(key, node, &config_->temporal_filter);
        else if (name == "ik") bool_value(key, node, &config_->ik);
        else if (name == "input_filter") bool_value(key, node, &config_->input_filter);
        else if (name == "mark") mark_value(key, node);
        else unknown(key, section);
      } else if (section == "calibration") {
        if (name == "countdown_s") double_value(key, node, 0.0, 60.0, &config_->calibration_countdown_s);
        else if (name == "control") string_value(key, node, &config_->control);
        else unknown(key, section);
      } else if (section == "vmc") {
        if (name == "target") string_value(key, node, &config_->vmc);
        else if (name == "bones") bones_value(key, node);
        else unknown(key, section);
      } else if (section == "record") {
        if (name == "path") string_value(key, node, &config_->record);
        else if (name == "sync_s") double_value(key, node, 0.01, 60.0, &config_->record_sync_s);
        else unknown(key, section);
      } else if (section == "run") {
        if (name == "seconds") double_value(key, node, 0.0, 1e9, &config_->seconds);
        else if (name == "status") status_value(key, node);
        else unknown(key, section);
      } else if (section == "board") {
        if (name == "lock_memory") bool_value(key, node, &config_->lock_memory);
        else if (name == "sched_fifo") int_value(key, node, 0, 99, &config_->sched_fifo);
        else if (name == "cpu") int_value(key, node, -1, 1023, &config_->cpu);
        else unknown(key, section);
      } else {
        fail(section_key, "unknown section [" + std::string(section) + "] (tracker, reconstruction, calibration, vmc, record, run, board)");
      }
    }
  }

  void fail(const toml::key& key, const std::string& what) {
    if (error_.empty()) error_ = path_ + ":" + std::to_string(key.source().begin.line) + ": " + what;
  }
  void unknown(const toml::key& key, std::string_view section) {
    fail(key, "unknown key '" + std::string(key.str()) + "' in [" + std::string(section) + "]");
  }
  void string_value(const toml::key& key, const toml::node& node, std::string* out) {
    if (const auto v = node.value<std::string>(); v && node.is_string()) *out = *v;
    else fail(key, "'" + std::string(key.str()) + "' must be a string");
  }
  void bool_value(const toml::key& key, const toml::node& node, bool* out) {
    if (node.is_boolean()) *out = *node.value<bool>();
    else fail(key, "'" + std::string(key.str()) + "' must be true or false");
  }
  void int_value(const toml::key& key, const toml::node& node, long long lo, long long hi, int* out) {
    const auto v = node.is_integer() ? node.value<long long>() : std::nullopt;
    if (v && *v >= lo && *v <= hi) *out = static_cast<int>(*v);
    else fail(key, "'" + std::string(key.str()) + "' must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  void double_value(const toml::key& key, const toml::node& node, double lo, double hi, double* out) {
    const auto v = node.is_number() ? node.value<double>() : std::nullopt;
    if (v && std::isfinite(*v) && *v >= lo && *v <= hi) *out = *v;
    else fail(key, "'" + std::string(key.str()) + "' must be a number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
  }
  void status_value(const toml::key& key, const toml::node& node) {
    const auto v = node.value<std::string>();
    if (v && *v == "auto") config_->status = StatusMode::automatic;
    else if (v && *v == "on") config_->status = StatusMode::always;
    else if (v && *v == "off") config_->status = StatusMode::never;
    else fail(key, "'status' must be \"auto\", \"on\" or \"off\"");
  }
  void mark_value(const toml::key& key, const toml::node& node) {
    const toml::array* array = node.as_array();
    std::vector<float> mark;
    if (array != nullptr) {
      for (const toml::node& element : *array) {
        const auto v = element.is_number() ? element.value<double>() : std::nullopt;
        if (!v || !std::isfinite(*v)) { mark.clear(); break; }
        mark.push_back(static_cast<float>(*v));
      }
    }
    if (mark.size() != 4 && mark.size() != 5) fail(key, "'mark' must be [YAW_DEG, X, Y, Z] or [YAW_DEG, X, Y, Z, SCALE]");
    else config_->mark = mark;
  }
  void bones_value(const toml::key& key, const toml::node& node) {
    const toml::table* table = node.as_table();
    if (table == nullptr) return fail(key, "'bones' must be a table of joint = \"HumanBodyBone\"");
    for (auto&& [joint, bone] : *table) {
      const auto v = bone.value<std::string>();
      if (!v || !bone.is_string()) return fail(joint, "bone of joint '" + std::string(joint.str()) + "' must be a string");
      config_->vmc_bones.emplace_back(std::string(joint.str()), *v);
    }
  }

  const std::string& path_;
  RunConfig* config_;
  std::string error_;
};

}  // namespace

std::string load_run_config(const std::string& path, RunConfig* config) {
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    return path + ":" + std::to_string(e.source().begin.line) + ": " + std::string(e.description());
  }
  return ConfigReader(path, config).read(root);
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
  std::string host;
  int port = 0;
  if (!config.vmc.empty() && !parse_host_port(config.vmc, &host, &port)) return "the VMC target '" + config.vmc + "' is not HOST:PORT";
  if (!config.control.empty() && config.control != "off" && !parse_host_port(config.control, &host, &port)) {
    return "the control port '" + config.control + "' is not HOST:PORT or off";
  }
  if (!(config.calibration_countdown_s >= 0.0 && config.calibration_countdown_s <= 60.0)) {
    return "the calibration countdown must lie in [0, 60] seconds";
  }
  if (config.transport != "auto" && config.transport != "termios" && config.transport != "libserialport") {
    return "transport must be auto, termios or libserialport, not '" + config.transport + "'";
  }
  if (!config.mark.empty() && config.mark.size() != 4 && config.mark.size() != 5) return "the mark takes YAW_DEG,X,Y,Z[,SCALE]";
  return "";
}

}  // namespace sparsecap::live
