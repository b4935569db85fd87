// sparsecap run: the command line of the capture daemon (platform/live, docs/run.md). A config
// file is read first; every option given on the command line overrides it.
#include "cmd_run.h"

#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "sparsecap/live/capture_daemon.h"
#ifdef SPARSECAP_HAS_CONSOLE
#include "sparsecap/console/console_server.h"
#endif
#include "sparsecap/live/run_config.h"

namespace sparsecap::app {

namespace {

/// The daemon, with the operator's console when config.http asks for it.
int run_with_console(const live::RunConfig& config) {
  if (config.http.empty()) return live::run_capture_daemon(config);
#ifdef SPARSECAP_HAS_CONSOLE
  console::ConsoleServerOptions options;
  if (!console::parse_http_address(config.http, &options.host, &options.port)) {
    std::fprintf(stderr, "sparsecap run: --http '%s': give PORT or ADDR:PORT\n", config.http.c_str());
    return 2;
  }
  if (!config.http_token_file.empty()) {
    std::string why;
    options.token = console::read_token_file(config.http_token_file, &why);
    if (options.token.empty()) {
      std::fprintf(stderr, "sparsecap run: --http-token-file %s\n", why.c_str());
      return 2;
    }
  }
  if (!config.record.empty()) {
    const bool folder = config.record.back() == '/' || std::filesystem::is_directory(config.record);
    options.take_folder = folder ? config.record : std::filesystem::path(config.record).parent_path().string();
    if (options.take_folder.empty()) options.take_folder = ".";
  }
  console::ConsolePublisher publisher;
  console::ConsoleServer server;
  if (const std::string why = server.start(options, &publisher); !why.empty()) {
    std::fprintf(stderr, "sparsecap run: %s\n", why.c_str());
    return 1;
  }
  std::printf("sparsecap run: console on http://%s:%d/\n", options.host.c_str(), server.port());
  std::fflush(stdout);
  const int status = live::run_capture_daemon(config, &publisher);
  server.stop();
  return status;
#else
  std::fprintf(stderr, "sparsecap run: --http: this build has no console (configured without libcpp-httplib-dev)\n");
  return 2;
#endif
}

}  // namespace

void add_run_command(CLI::App& app, int* exit_status) {
  struct Args {
    live::RunConfig cli;
    std::string config_file, status = "auto";
    bool no_mlock = false, no_filter = false, no_ik = false, no_input_filter = false;
    /// Copies each option given on the command line into the config read from the file.
    std::vector<std::pair<CLI::Option*, std::function<void(live::RunConfig&)>>> overrides;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd =
      app.add_subcommand("run", "The live capture daemon: trackers -> calibration -> poses -> VMC and a BVH take");
  auto over = [&](CLI::Option* option, std::function<void(live::RunConfig&)> copy) {
    a->overrides.emplace_back(option, std::move(copy));
  };
  live::RunConfig& c = a->cli;
  Args* args = a.get();
  cmd->add_option("--config", a->config_file, "TOML config file of the show (docs/run.md); options override it");
  over(cmd->add_option("--db", c.db, "Motion database blob"), [args](live::RunConfig& r) { r.db = args->cli.db; });
  over(cmd->add_option("--port", c.port, "Tracker serial device (or the emulator's pty link)"),
       [args](live::RunConfig& r) { r.port = args->cli.port; });
  over(cmd->add_option("--baud", c.baud, "9600, 19200, 38400, 57600 or 115200 (default)"),
       [args](live::RunConfig& r) { r.baud = args->cli.baud; });
  over(cmd->add_option("--stations", c.stations,
                       "IS-900 station of each sensor of the database's set (default 1,2,3,4,5)"),
       [args](live::RunConfig& r) { r.stations = args->cli.stations; });
  over(cmd->add_option("--transport", c.transport, "auto (default), termios or libserialport"),
       [args](live::RunConfig& r) { r.transport = args->cli.transport; });
  over(cmd->add_option("--calibration-countdown", c.calibration_countdown_s,
                       "Seconds from a calibration request (SIGUSR1, --control, the 'c' key) to the T-pose window "
                       "taken (default 3)")
           ->check(CLI::Range(0.0, 60.0)),
       [args](live::RunConfig& r) { r.calibration_countdown_s = args->cli.calibration_countdown_s; });
  over(cmd->add_option("--control", c.control,
                       "UDP port of the VMC calibration request (/VMC/Ext/Set/Calib/Exec), HOST:PORT or off (default "
                       "127.0.0.1:39540)"),
       [args](live::RunConfig& r) { r.control = args->cli.control; });
  over(cmd->add_option("--vmc", c.vmc, "Stream VMC (OSC over UDP) to HOST:PORT (receivers listen on 39539)"),
       [args](live::RunConfig& r) { r.vmc = args->cli.vmc; });
  over(cmd->add_option("--record", c.record,
                       "Record the take as BVH (crash-safe; a recalibration starts the next take: NAME-002.bvh, or "
                       "FOLDER/take-NNN.bvh; docs/run.md)"),
       [args](live::RunConfig& r) { r.record = args->cli.record; });
  over(cmd->add_option("--record-sync", c.record_sync_s, "Longest seconds between syncs of the take (default 0.5)")
           ->check(CLI::Range(0.01, 60.0)),
       [args](live::RunConfig& r) { r.record_sync_s = args->cli.record_sync_s; });
  over(cmd->add_option("--method", c.method,
                       "auto (default: krr on a blob with the global model, else kcca), ik, nn, blend, linear, kcca, "
                       "kcca-global, krr"),
       [args](live::RunConfig& r) { r.method = args->cli.method; });
  over(cmd->add_option("--k", c.k, "Neighbours per frame")->check(CLI::Range(1, 32)),
       [args](live::RunConfig& r) { r.k = args->cli.k; });
  over(
      cmd->add_flag("--input-filter", c.input_filter, "Kalman-filter each sensor before features and IK (the default)"),
      [args](live::RunConfig& r) { r.input_filter = true; });
  over(cmd->add_flag("--no-input-filter", a->no_input_filter, "Raw sensor samples (the paper's pipeline)"),
       [](live::RunConfig& r) { r.input_filter = false; });
  over(cmd->add_flag("--no-filter", a->no_filter, "Disable the temporal filter"),
       [](live::RunConfig& r) { r.temporal_filter = false; });
  over(cmd->add_flag("--no-ik", a->no_ik, "Disable the limb IK"), [](live::RunConfig& r) { r.ik = false; });
  over(
      cmd->add_option("--mark", c.mark, "The T-pose is held on a surveyed mark: YAW_DEG,X,Y,Z[,SCALE]")->delimiter(','),
      [args](live::RunConfig& r) { r.mark = args->cli.mark; });
  over(cmd->add_option("--seconds", c.seconds, "Stop after this many seconds (default: at SIGINT or SIGTERM)")
           ->check(CLI::NonNegativeNumber),
       [args](live::RunConfig& r) { r.seconds = args->cli.seconds; });
  over(cmd->add_option("--status", a->status, "Live status line: auto (on a terminal, default), on, off")
           ->check(CLI::IsMember({"auto", "on", "off"})),
       [args](live::RunConfig& r) {
         r.status = args->status == "on"    ? live::StatusMode::always
                    : args->status == "off" ? live::StatusMode::never
                                            : live::StatusMode::automatic;
       });
  over(cmd->add_option("--http", c.http,
                       "Serve the operator's console on ADDR:PORT (a port alone: 127.0.0.1; docs/run.md)"),
       [args](live::RunConfig& r) { r.http = args->cli.http; });
  over(cmd->add_option("--http-token-file", c.http_token_file,
                       "File whose first line is the console's control token (needed off loopback)"),
       [args](live::RunConfig& r) { r.http_token_file = args->cli.http_token_file; });
  over(cmd->add_flag("--no-mlock", a->no_mlock, "Do not lock the process's memory"),
       [](live::RunConfig& r) { r.lock_memory = false; });
  over(cmd->add_option("--sched-fifo", c.sched_fifo, "Run with SCHED_FIFO at this priority (1-99)")
           ->check(CLI::Range(1, 99)),
       [args](live::RunConfig& r) { r.sched_fifo = args->cli.sched_fifo; });
  over(cmd->add_option("--cpu", c.cpu, "Pin the daemon to this CPU")->check(CLI::NonNegativeNumber),
       [args](live::RunConfig& r) { r.cpu = args->cli.cpu; });
  cmd->callback([a, exit_status] {
    live::RunConfig config;
    if (!a->config_file.empty()) {
      if (const std::string why = live::load_run_config(a->config_file, &config); !why.empty()) {
        std::fprintf(stderr, "sparsecap run: %s\n", why.c_str());
        *exit_status = 2;
        return;
      }
    }
    for (const auto& [option, copy] : a->overrides) {
      if (option->count() > 0) copy(config);
    }
    *exit_status = run_with_console(config);
  });
}

}  // namespace sparsecap::app
