// What `sparsecap run` is told (docs/run.md): the show's settings, read from a TOML file a crew
// edits per show and overridden by the command line. Start-up code: allocates, never runs in
// the frame loop.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace sparsecap::live {

/// The VMC performer port on the loopback, where the control port listens by default.
inline constexpr const char* kDefaultControl = "127.0.0.1:39540";

/// When the one-line status is drawn.
enum class StatusMode { automatic, always, never };

struct RunConfig {
  /// Motion database blob.
  std::string db;
  /// Tracker serial device (a pty path works: the termios transport is chosen for /dev/pts).
  std::string port;
  int baud = 115200;
  /// IS-900 station of each sensor of the database's set, in set order, comma-separated.
  std::string stations = "1,2,3,4,5";
  /// "termios", "libserialport" or "auto" (termios for pseudo-terminals, else libserialport).
  std::string transport = "auto";

  /// Reconstruction: method name (auto = the product pipeline, ik, nn, blend, linear, kcca,
  /// kcca-global, krr), neighbours, stages.
  std::string method = "auto";
  int k = 8;
  bool temporal_filter = true;
  bool ik = true;
  bool input_filter = true;
  /// The T-pose is held on a surveyed mark: YAW_DEG, X, Y, Z[, SCALE]; empty: fitted.
  std::vector<float> mark;

  /// Calibrate on demand: seconds from the request (SIGUSR1, the control port, the 'c' key) to
  /// the time of the still window taken.
  double calibration_countdown_s = 3.0;
  /// UDP control port HOST:PORT for the VMC calibration request; "off": none; empty: the
  /// default kDefaultControl, with a warning (not an error) when it cannot be bound.
  std::string control;

  /// VMC target HOST:PORT; empty: no streaming.
  std::string vmc;
  /// Overrides of the skeleton joint -> Unity HumanBodyBones map ({joint, bone}; bone "" drops
  /// the joint).
  std::vector<std::pair<std::string, std::string>> vmc_bones;
  /// "FILE:LINE" of each vmc_bones entry read from a config file (parallel to vmc_bones; empty
  /// for entries given otherwise), for the daemon's message on a joint the skeleton lacks.
  std::vector<std::string> vmc_bone_sources;

  /// BVH take to record; empty: no recording.
  std::string record;
  /// Longest time between two fdatasync of the take (the power-loss window), seconds.
  double record_sync_s = 0.5;

  /// Stop after this many seconds (0: until SIGINT or SIGTERM).
  double seconds = 0.0;
  StatusMode status = StatusMode::automatic;
  /// The operator's console (platform/console): "ADDR:PORT" or "PORT" (127.0.0.1); "" = off.
  /// Off loopback its control actions need the token read from http_token_file.
  std::string http;
  std::string http_token_file;

  /// Board: lock memory (warn when not permitted), SCHED_FIFO priority (0: not), CPU (-1: any).
  bool lock_memory = true;
  int sched_fifo = 0;
  int cpu = -1;
};

/// Reads a TOML config file into *config (keys absent from the file keep their values).
/// Returns "" on success, else one message "FILE:LINE: what", or "FILE: what" when the file
/// cannot be read, is not a regular file (a folder, a device, a FIFO: refused unread) or is
/// larger than platform::kMaxConfigFileBytes. An unknown key, a value of the wrong type or out
/// of range (baud not an IS-900 rate, stations not 1-9/A-C characters, transport, method, VMC
/// target not HOST:PORT, an empty db, port or target, a mark not finite or with a scale <= 0,
/// a bone not a Unity HumanBodyBones name) is an error with its line.
std::string load_run_config(const std::string& path, RunConfig* config);
/// load_run_config on text already in memory; path names it in messages.
std::string parse_run_config(std::string_view text, const std::string& path, RunConfig* config);

/// Checks what the daemon needs (db, port, and every range load_run_config checks, for values
/// given on the command line). "" when fine, else a message.
std::string check_run_config(const RunConfig& config);

/// Checks a mark (YAW_DEG, X, Y, Z[, SCALE]): empty, or 4 or 5 finite values with SCALE > 0.
/// "" when fine, else a message.
std::string check_mark(const std::vector<float>& mark);

/// Splits "HOST:PORT"; false when malformed or the port is outside 1..65535.
bool parse_host_port(const std::string& text, std::string* out_host, int* out_port);

}  // namespace sparsecap::live
