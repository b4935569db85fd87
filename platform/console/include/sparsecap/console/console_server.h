// The operator's console (docs/run.md, "Console"): one page (console.html/.css/.js, compiled
// into the binary) and a small HTTP API on cpp-httplib, served by a fixed pool of threads that
// read the frame loop's snapshots (ConsolePublisher) and never touch the loop otherwise.
//
// Limits: at most max_clients connections are served at once (one more is answered 503 and
// closed); a request must arrive whole (line, headers, body) within request_timeout_s or the
// connection is dropped (slowloris); bodies over max_body_bytes get 413, more than max_headers
// header lines 431; a client that stops reading is dropped after write_timeout_s. Control
// actions (calibrate, start or stop a take, delete a take) are POST only and, when a token is
// set, need `Authorization: Bearer TOKEN` (compared in constant time; 401 without it). Takes are
// served and deleted by name from the take folder only: a name that is not NAME.bvh of
// [A-Za-z0-9._-] (so no '/', no "..") or not a regular file there gets 404.
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "sparsecap/console/console_publisher.h"

namespace sparsecap::console {

struct ConsoleServerOptions {
  std::string host = "127.0.0.1";
  int port = 0;             ///< 0 picks a free port (port())
  std::string token;        ///< "" = control actions need none (loopback only)
  std::string take_folder;  ///< where the takes are; "" = none
  int max_clients = 16;
  double request_timeout_s = 5.0;
  int write_timeout_s = 5;
  std::size_t max_body_bytes = 4096;
  int max_headers = 64;
  double events_hz = 30.0;  ///< server-sent events rate
};

/// "PORT" or "HOST:PORT" (HOST may be [v6]); false when malformed or the port is outside
/// 0..65535 (0: a free one, picked at start). A port alone means 127.0.0.1.
bool parse_http_address(const std::string& text, std::string* host, int* port);
/// 127.0.0.0/8, ::1 and "localhost".
bool is_loopback_host(const std::string& host);
/// Equal strings, in a time that depends on their lengths only.
bool constant_time_equal(const std::string& a, const std::string& b);
/// Reads a token file: its first line, trimmed; "" and why in *why when unusable.
std::string read_token_file(const std::string& path, std::string* why);
/// A take name the console serves: NAME.bvh of [A-Za-z0-9._-], not starting with '.', no "..".
bool is_take_name(const std::string& name);

class ConsoleServer {
 public:
  ConsoleServer();
  ~ConsoleServer();
  ConsoleServer(const ConsoleServer&) = delete;
  ConsoleServer& operator=(const ConsoleServer&) = delete;

  /// Binds and starts serving snapshots of publisher (which must outlive the server). "" or why
  /// not (the address is in use, off loopback without a token, ...).
  std::string start(const ConsoleServerOptions& options, ConsolePublisher* publisher);
  /// Stops accepting, ends the event streams and joins the threads. Harmless when not started.
  void stop();
  int port() const;

  /// Serves the bytes of one connection from memory, with no socket and no thread, through the
  /// same parser, limits and routes (an event stream ends after its first event); returns the
  /// bytes answered. For tests and the fuzz target (tests/fuzz/fuzz_console_http.cpp). The
  /// first call binds the options and publisher; a server that is serving refuses ("").
  std::string serve_bytes(const ConsoleServerOptions& options, ConsolePublisher* publisher, std::string_view request);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace sparsecap::console
