#include "sparsecap/console/console_server.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <unistd.h>

#include <httplib.h>

#include "sparsecap/console/snapshot_json.h"
#include "sparsecap/console/web_files.h"

namespace sparsecap::console {

bool parse_http_address(const std::string& text, std::string* host, int* port) {
  std::string h = "127.0.0.1", p = text;
  const std::size_t colon = text.rfind(':');
  if (colon != std::string::npos) {
    h = text.substr(0, colon);
    p = text.substr(colon + 1);
    if (h.size() >= 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
    if (h.empty()) return false;
  }
  if (p.empty() || p.size() > 5 || !std::all_of(p.begin(), p.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return false;
  const int n = std::stoi(p);
  if (n < 0 || n > 65535) return false;  // 0: a free port, picked at start
  *host = h;
  *port = n;
  return true;
}

bool is_loopback_host(const std::string& host) {
  if (host == "localhost" || host == "::1") return true;
  in_addr a{};
  return ::inet_pton(AF_INET, host.c_str(), &a) == 1 && (ntohl(a.s_addr) >> 24) == 127;
}

bool constant_time_equal(const std::string& a, const std::string& b) {
  const std::size_t n = std::max(a.size(), b.size());
  unsigned diff = a.size() == b.size() ? 0u : 1u;
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char x = i < a.size() ? static_cast<unsigned char>(a[i]) : 0;
    const unsigned char y = i < b.size() ? static_cast<unsigned char>(b[i]) : 0;
    diff |= static_cast<unsigned>(x ^ y);
  }
  return diff == 0;
}

std::string read_token_file(const std::string& path, std::string* why) {
  std::ifstream in(path);
  std::string line;
  if (!in || !std::getline(in, line)) {
    *why = path + ": cannot read the token";
    return "";
  }
  while (!line.empty() && (line.back() == '\r' || line.back() == ' ' || line.back() == '\t')) line.pop_back();
  const std::size_t first = line.find_first_not_of(" \t");
  line = first == std::string::npos ? "" : line.substr(first);
  if (line.size() < 16) {
    *why = path + ": the token must be at least 16 characters";
    return "";
  }
  return line;
}

bool is_take_name(const std::string& name) {
  if (name.size() < 5 || name.size() > 120 || name[0] == '.' || name.find("..") != std::string::npos) return false;
  if (name.compare(name.size() - 4, 4, ".bvh") != 0) return false;
  return std::all_of(name.begin(), name.end(), [](char c) {
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') || c == '.' || c == '_' ||
           c == '-';
  });
}

namespace {

using Clock = std::chrono::steady_clock;

/// A connection's socket as httplib's Stream, with a deadline on reading the request: reads
/// after it fail, so a request that trickles in (slowloris) is dropped.
class DeadlineStream final : public httplib::Stream {
 public:
  DeadlineStream(int fd, int write_timeout_s) : fd_(fd), write_timeout_ms_(1000 * write_timeout_s) {}
  void set_deadline(Clock::time_point t) { deadline_ = t; }
  bool is_readable() const override { return wait(POLLIN, remaining_ms()) > 0; }
  bool is_writable() const override { return wait(POLLOUT, write_timeout_ms_) > 0; }
  ssize_t read(char* ptr, size_t size) override {
    if (wait(POLLIN, remaining_ms()) <= 0) return -1;
    return ::recv(fd_, ptr, size, 0);
  }
  ssize_t write(const char* ptr, size_t size) override {
    if (wait(POLLOUT, write_timeout_ms_) <= 0) return -1;
    return ::send(fd_, ptr, size, MSG_NOSIGNAL);
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override { address(false, ip, port); }
  void get_local_ip_and_port(std::string& ip, int& port) const override { address(true, ip, port); }
  socket_t socket() const override { return fd_; }

 private:
  int remaining_ms() const {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline_ - Clock::now()).count();
    return static_cast<int>(std::max<long long>(0, left));
  }
  int wait(short events, int timeout_ms) const {
    pollfd p{fd_, events, 0};
    int r;
    do {
      r = ::poll(&p, 1, timeout_ms);
    } while (r < 0 && errno == EINTR);
    return r > 0 && (p.revents & (events | POLLHUP | POLLERR)) != 0 ? 1 : r;
  }
  void address(bool local, std::string& ip, int& port) const {
    sockaddr_storage a{};
    socklen_t n = sizeof(a);
    const int r = local ? ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n)
                        : ::getpeername(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    ip.clear();
    port = 0;
    if (r != 0) return;
    char text[INET6_ADDRSTRLEN] = {};
    if (a.ss_family == AF_INET) {
      const auto* v4 = reinterpret_cast<const sockaddr_in*>(&a);
      ::inet_ntop(AF_INET, &v4->sin_addr, text, sizeof(text));
      port = ntohs(v4->sin_port);
    } else if (a.ss_family == AF_INET6) {
      const auto* v6 = reinterpret_cast<const sockaddr_in6*>(&a);
      ::inet_ntop(AF_INET6, &v6->sin6_addr, text, sizeof(text));
      port = ntohs(v6->sin6_port);
    }
    ip = text;
  }
  int fd_;
  int write_timeout_ms_;
  Clock::time_point deadline_ = Clock::now();
};

/// One connection's bytes in memory (ConsoleServer::serve_bytes); writes past 1 MiB fail.
class MemoryStream final : public httplib::Stream {
 public:
  explicit MemoryStream(std::string_view in) : in_(in) {}
  bool is_readable() const override { return at_ < in_.size(); }
  bool is_writable() const override { return out.size() < kMaxOut; }
  ssize_t read(char* ptr, size_t size) override {
    const std::size_t n = std::min(size, in_.size() - at_);
    std::memcpy(ptr, in_.data() + at_, n);
    at_ += n;
    return static_cast<ssize_t>(n);
  }
  ssize_t write(const char* ptr, size_t size) override {
    if (out.size() + size > kMaxOut) return -1;
    out.append(ptr, size);
    return static_cast<ssize_t>(size);
  }
  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = "127.0.0.1";
    port = 40000;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = "127.0.0.1";
    port = 8080;
  }
  socket_t socket() const override { return INVALID_SOCKET; }
  std::string out;

 private:
  static constexpr std::size_t kMaxOut = 1 << 20;
  std::string_view in_;
  std::size_t at_ = 0;
};

thread_local bool t_refuse = false;  ///< set by the pool for a connection over the limit

/// max_clients threads; a connection arriving while all are busy is refused at once (503).
class LimitedPool final : public httplib::TaskQueue {
 public:
  explicit LimitedPool(int threads) {
    for (int i = 0; i < threads; ++i) workers_.emplace_back([this] { work(); });
  }
  void enqueue(std::function<void()> fn) override {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (busy_ + static_cast<int>(jobs_.size()) < static_cast<int>(workers_.size())) {
        jobs_.push_back(std::move(fn));
        cv_.notify_one();
        return;
      }
    }
    t_refuse = true;  // on the accepting thread: answers 503 without reading
    fn();
    t_refuse = false;
  }
  void shutdown() override {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    cv_.notify_all();
    for (std::thread& t : workers_) t.join();
  }

 private:
  void work() {
    for (;;) {
      std::function<void()> fn;
      {
        std::unique_lock<std::mutex> lock(mutex_);
        cv_.wait(lock, [this] { return stop_ || !jobs_.empty(); });
        if (jobs_.empty()) return;
        fn = std::move(jobs_.front());
        jobs_.pop_front();
        ++busy_;
      }
      fn();
      std::lock_guard<std::mutex> lock(mutex_);
      --busy_;
    }
  }
  std::vector<std::thread> workers_;
  std::deque<std::function<void()>> jobs_;
  std::mutex mutex_;
  std::condition_variable cv_;
  int busy_ = 0;
  bool stop_ = false;
};

/// httplib's server with the connection loop of this file (DeadlineStream, the refusal).
class BoundedServer final : public httplib::Server {
 public:
  ConsoleServerOptions options;

  /// The connection loop on memory (serve_bytes).
  std::string serve(std::string_view bytes) {
    MemoryStream stream(bytes);
    for (int served = 0; served < 100 && stream.is_readable(); ++served) {
      bool closed = false;
      if (!process_request(stream, served == 99, closed, nullptr) || closed) break;
    }
    return stream.out;
  }

 private:
  bool process_and_close_socket(socket_t sock) override {
    if (t_refuse) {
      static const char kBusy[] = "HTTP/1.1 503 Service Unavailable\r\nContent-Length: 0\r\nConnection: close\r\n\r\n";
      (void)::send(sock, kBusy, sizeof(kBusy) - 1, MSG_NOSIGNAL | MSG_DONTWAIT);
    } else {
      // At most 32 KiB queued by the server for a client: one that stops reading blocks its writes
      // within seconds, and the write timeout drops it.
      const int send_buffer = 32 * 1024;
      (void)::setsockopt(sock, SOL_SOCKET, SO_SNDBUF, &send_buffer, sizeof(send_buffer));
      DeadlineStream stream(sock, options.write_timeout_s);
      const auto budget = std::chrono::milliseconds(static_cast<long long>(1e3 * options.request_timeout_s));
      for (int served = 0; served < 100; ++served) {
        // Waits for the next request of a kept-alive connection, then gives it the budget.
        stream.set_deadline(Clock::now() + (served == 0 ? budget : std::chrono::milliseconds(2000)));
        if (!stream.is_readable()) break;
        stream.set_deadline(Clock::now() + budget);
        bool closed = false;
        if (!process_request(stream, served == 99, closed, nullptr) || closed) break;
      }
    }
    ::shutdown(sock, SHUT_RDWR);
    ::close(sock);
    return true;
  }
};

}  // namespace

struct ConsoleServer::Impl {
  ConsoleServerOptions options;
  ConsolePublisher* publisher = nullptr;
  BoundedServer server;
  std::thread listener;
  std::atomic<bool> stopping{false};
  bool configured = false, in_memory = false;
  int port = 0;

  bool authorised(const httplib::Request& req) const {
    if (options.token.empty()) return true;
    const std::string h = req.get_header_value("Authorization");
    const std::string prefix = "Bearer ";
    return h.size() > prefix.size() && h.compare(0, prefix.size(), prefix) == 0 &&
           constant_time_equal(h.substr(prefix.size()), options.token);
  }
  void control(const char* path, std::function<std::string(const httplib::Request&)> action) {
    server.Post(path, [this, action](const httplib::Request& req, httplib::Response& res) {
      if (!authorised(req)) {
        res.status = 401;
        res.set_header("WWW-Authenticate", "Bearer");
        res.set_content("{\"error\":\"a token is needed\"}\n", "application/json");
        return;
      }
      // An action answers "" or "CODE why" (CODE a 4xx status).
      const std::string why = action(req);
      const bool coded = why.size() > 4 && why[0] == '4';
      if (!why.empty()) res.status = coded ? std::stoi(why.substr(0, 3)) : 409;
      res.set_content(
          why.empty() ? "{\"ok\":true}\n" : "{\"error\":\"" + json_escape(coded ? why.substr(4) : why) + "\"}\n",
          "application/json");
    });
    server.Get(path, [](const httplib::Request&, httplib::Response& res) {
      res.status = 405;
      res.set_header("Allow", "POST");
      res.set_content("{\"error\":\"POST only\"}\n", "application/json");
    });
  }
  /// The take's path in the take folder, "" when the name is not one served (404).
  std::string take_path(const std::string& name) const {
    if (options.take_folder.empty() || !is_take_name(name)) return "";
    const std::string path = (std::filesystem::path(options.take_folder) / name).string();
    struct stat st {};
    if (::lstat(path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) return "";
    return path;
  }
  void routes();
  void configure(const ConsoleServerOptions& o, ConsolePublisher* p) {
    options = o;
    publisher = p;
    server.options = o;
    const int clients = std::max(1, o.max_clients);
    server.new_task_queue = [clients] { return new LimitedPool(clients); };
    server.set_payload_max_length(o.max_body_bytes);
    server.set_keep_alive_max_count(100);
    server.set_write_timeout(o.write_timeout_s, 0);
    routes();
    configured = true;
  }
};

void ConsoleServer::Impl::routes() {
  for (const WebFile& f : web_files()) {
    const std::string route = std::string("/") + (std::string(f.name) == "console.html" ? "" : f.name);
    server.Get(route, [&f](const httplib::Request&, httplib::Response& res) {
      res.set_content(reinterpret_cast<const char*>(f.data), f.size, f.type);
      res.set_header("Cache-Control", "no-cache");
    });
  }
  server.Get("/api/state", [this](const httplib::Request&, httplib::Response& res) {
    ConsoleSnapshot s;
    publisher->read(&s);
    res.set_content(snapshot_json(s, !options.token.empty()), "application/json");
  });
  server.Get("/api/events", [this](const httplib::Request&, httplib::Response& res) {
    res.set_header("Cache-Control", "no-cache");
    auto last = std::make_shared<std::uint64_t>(0);
    res.set_chunked_content_provider("text/event-stream", [this, last](size_t, httplib::DataSink& sink) {
      if (!in_memory)
        std::this_thread::sleep_for(std::chrono::microseconds(static_cast<long long>(1e6 / options.events_hz)));
      if (stopping.load()) return false;
      ConsoleSnapshot s;
      publisher->read(&s);
      if (s.sequence == *last) return sink.write(": idle\n\n", 8);
      *last = s.sequence;
      const std::string event = "data: " + snapshot_json(s, !options.token.empty()) + "\n\n";
      if (!sink.write(event.data(), event.size())) return false;
      if (in_memory) sink.done();  // serve_bytes: one event
      return true;
    });
  });
  server.Get("/api/takes", [this](const httplib::Request&, httplib::Response& res) {
    ConsoleSnapshot s;
    publisher->read(&s);
    std::vector<std::pair<std::string, std::uintmax_t>> takes;
    std::error_code e;
    if (!options.take_folder.empty()) {
      for (const auto& entry : std::filesystem::directory_iterator(options.take_folder, e)) {
        const std::string name = entry.path().filename().string();
        std::error_code e2;
        if (is_take_name(name) && entry.is_regular_file(e2)) takes.emplace_back(name, entry.file_size(e2));
      }
    }
    std::sort(takes.begin(), takes.end());
    std::string out = "{\"folder\":\"" + json_escape(options.take_folder) + "\",\"takes\":[";
    for (std::size_t i = 0; i < takes.size(); ++i) {
      out += (i > 0 ? "," : "") + std::string("{\"name\":\"") + json_escape(takes[i].first) +
             "\",\"bytes\":" + std::to_string(takes[i].second) +
             ",\"recording\":" + (takes[i].first == s.take_name.data() ? "true" : "false") + "}";
    }
    res.set_content(out + "]}\n", "application/json");
  });
  server.Get(R"(/takes/(.*))", [this](const httplib::Request& req, httplib::Response& res) {
    const std::string path = take_path(req.matches[1]);
    auto in = std::make_shared<std::ifstream>(path, std::ios::binary);
    if (path.empty() || !*in) {
      res.status = 404;
      res.set_content("no such take\n", "text/plain");
      return;
    }
    res.set_header("Content-Disposition", "attachment; filename=\"" + std::string(req.matches[1]) + "\"");
    res.set_chunked_content_provider("application/octet-stream", [in](size_t, httplib::DataSink& sink) {
      std::vector<char> chunk(64 * 1024);
      in->read(chunk.data(), static_cast<std::streamsize>(chunk.size()));
      const auto n = static_cast<std::size_t>(in->gcount());
      if (n > 0 && !sink.write(chunk.data(), n)) return false;
      if (n < chunk.size()) sink.done();
      return true;
    });
  });
  control("/api/calibrate", [this](const httplib::Request&) {
    publisher->request_calibration();
    return std::string();
  });
  control("/api/take/start", [this](const httplib::Request&) {
    ConsoleSnapshot s;
    publisher->read(&s);
    if (!s.record_enabled) return std::string("409 recording is off (sparsecap run --record)");
    publisher->request_start_take();
    return std::string();
  });
  control("/api/take/stop", [this](const httplib::Request&) {
    publisher->request_stop_take();
    return std::string();
  });
  control("/api/take/delete", [this](const httplib::Request& req) {
    const std::string name = req.get_param_value("name");
    const std::string path = take_path(name);
    if (path.empty()) return std::string("404 no such take");
    ConsoleSnapshot s;
    publisher->read(&s);
    if (name == s.take_name.data()) return std::string("409 the take is being recorded: stop it first");
    std::error_code e;
    return std::filesystem::remove(path, e) ? std::string() : "409 " + e.message();
  });
  // Header count and anything unknown.
  server.set_pre_routing_handler([this](const httplib::Request& req, httplib::Response& res) {
    if (static_cast<int>(req.headers.size()) > options.max_headers) {
      res.status = 431;
      res.set_content("too many header lines\n", "text/plain");
      return httplib::Server::HandlerResponse::Handled;
    }
    return httplib::Server::HandlerResponse::Unhandled;
  });
}

ConsoleServer::ConsoleServer() : impl_(std::make_unique<Impl>()) {}
ConsoleServer::~ConsoleServer() { stop(); }

std::string ConsoleServer::start(const ConsoleServerOptions& options, ConsolePublisher* publisher) {
  if (!is_loopback_host(options.host) && options.token.empty()) {
    return "--http " + options.host + ": off loopback the console needs a token (--http-token-file)";
  }
  Impl& m = *impl_;
  if (m.configured) return "the console server was started before";
  m.configure(options, publisher);
  m.port = options.port == 0 ? m.server.bind_to_any_port(options.host)
                             : (m.server.bind_to_port(options.host, options.port) ? options.port : -1);
  if (m.port <= 0)
    return "--http " + options.host + ":" + std::to_string(options.port) +
           ": cannot listen (address in use or not local)";
  m.listener = std::thread([&m] { m.server.listen_after_bind(); });
  return "";
}

void ConsoleServer::stop() {
  Impl& m = *impl_;
  if (!m.listener.joinable()) return;
  m.stopping.store(true);
  m.server.stop();
  m.listener.join();
}

int ConsoleServer::port() const { return impl_->port; }

std::string ConsoleServer::serve_bytes(const ConsoleServerOptions& options, ConsolePublisher* publisher,
                                       std::string_view request) {
  Impl& m = *impl_;
  if (m.listener.joinable()) return "";
  if (!m.configured) {
    m.in_memory = true;
    m.configure(options, publisher);
  }
  return m.server.serve(request);
}

}  // namespace sparsecap::console
