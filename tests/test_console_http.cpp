// The console's HTTP side under hostile clients (docs/run.md, "Console"): `sparsecap run --http`
// with a token, fed by sim-is900 on a pty, gets bad request lines, an oversized header, too many
// headers, an oversized body, a slowloris request, path traversal, missing and wrong tokens,
// control by GET and more clients than it serves; each gets its answer (or is dropped), and
// capture never stops: the frames keep coming at the tracker's rate throughout.
#include <doctest/doctest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>
#include <csignal>

#include "run_daemon_test_support.h"
#include "socket_test_support.h"

namespace {

const std::string kToken = "s3cret-console-token-0123";

using sparsecap::test::connect_to;

/// The decimal number right after the first occurrence of prefix in text (at least one digit),
/// or -1 when there is none. (No std::regex: GCC 12 warns inside it under the sanitizers.)
long number_after(const std::string& text, const std::string& prefix) {
  const std::size_t at = text.find(prefix);
  if (at == std::string::npos) return -1;
  std::size_t i = at + prefix.size();
  long value = -1;
  for (; i < text.size() && text[i] >= '0' && text[i] <= '9' && value < 100000000; ++i) {
    value = (value < 0 ? 0 : value * 10) + (text[i] - '0');
  }
  return value;
}

/// One request on its own connection ("Connection: close" added when absent); the status code
/// of the answer, 0 when the server closed without one.
int status_of(int port, const std::string& request, std::string* body = nullptr) {
  const int fd = connect_to(port);
  (void)::send(fd, request.data(), request.size(), MSG_NOSIGNAL);
  const std::string answer = sparsecap::test::read_until_closed(fd, 8.0);
  ::close(fd);
  if (body != nullptr) *body = answer;
  // "HTTP/1.0 NNN" or "HTTP/1.1 NNN" at the very start.
  if (answer.size() < 12 || (answer.compare(0, 9, "HTTP/1.0 ") != 0 && answer.compare(0, 9, "HTTP/1.1 ") != 0))
    return 0;
  const long code = number_after(answer.substr(0, 12), answer.substr(0, 9));
  return code >= 100 && code <= 999 ? static_cast<int>(code) : 0;
}

std::string get(const std::string& target, const std::string& headers = "") {
  return "GET " + target + " HTTP/1.1\r\nHost: box\r\n" + headers + "Connection: close\r\n\r\n";
}
std::string post(const std::string& target, const std::string& headers = "") {
  return "POST " + target + " HTTP/1.1\r\nHost: box\r\n" + headers + "Content-Length: 0\r\nConnection: close\r\n\r\n";
}

/// Frames received so far, from the console's state.
long frames_now(int port) {
  std::string body;
  if (status_of(port, get("/api/state"), &body) != 200) return -1;
  return number_after(body, "\"frames\":");
}

}  // namespace

TEST_CASE("malformed and hostile HTTP gets its answers and capture never stops") {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("sparsecap-console-http-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string tool = SPARSECAP_TOOL_PROGRAM;
  auto run = [&](const std::vector<std::string>& args) {
    CHECK(sparsecap::test::wait_program(sparsecap::test::spawn_program(args, dir / "prep.log"), 120.0) == 0);
  };
  run({tool, "synth-clip", "-o", (dir / "db.bvh").string(), "--seconds", "60", "--seed", "1"});
  run({tool, "synth-clip", "-o", (dir / "play.bvh").string(), "--seconds", "30", "--seed", "2"});
  run({tool, "bake", "-o", (dir / "db.blob").string(), "--tpose", "--fps", "60", "--units", "cm",
       (dir / "db.bvh").string()});
  std::ofstream(dir / "token") << kToken << "\n";
  fs::create_directories(dir / "takes");
  std::ofstream(dir / "secret.bvh") << "outside the take folder\n";

  const pid_t emulator =
      sparsecap::test::spawn_program({tool, "sim-is900", "--clip", (dir / "play.bvh").string(), "--link",
                                      (dir / "is900").string(), "--seed", "11", "--tpose-hold", "3"},
                                     dir / "sim.log");
  const pid_t daemon = sparsecap::test::spawn_program(
      {SPARSECAP_PROGRAM, "run", "--db", (dir / "db.blob").string(), "--port", (dir / "is900").string(), "--record",
       (dir / "takes").string() + "/", "--http", "127.0.0.1:0", "--http-token-file", (dir / "token").string(),
       "--status", "off", "--control", "off", "--no-mlock", "--seconds", "60"},
      dir / "run.log");
  int port = 0;
  for (const double end = sparsecap::test::now_s() + 20.0; port == 0 && sparsecap::test::now_s() < end;) {
    std::ifstream log(dir / "run.log");
    const std::string text((std::istreambuf_iterator<char>(log)), std::istreambuf_iterator<char>());
    const long found = number_after(text, "console on http://127.0.0.1:");
    if (found > 0 && found <= 65535)
      port = static_cast<int>(found);
    else
      usleep(50000);
  }
  REQUIRE(port > 0);
  // Streaming first.
  for (const double end = sparsecap::test::now_s() + 20.0; frames_now(port) < 60 && sparsecap::test::now_s() < end;)
    usleep(100000);
  const double t0 = sparsecap::test::now_s();
  const long frames0 = frames_now(port);
  REQUIRE(frames0 >= 60);

  // The page and the API answer.
  std::string body;
  CHECK(status_of(port, get("/"), &body) == 200);
  CHECK(body.find("<canvas") != std::string::npos);
  CHECK(status_of(port, get("/console.js")) == 200);
  CHECK(status_of(port, get("/api/takes")) == 200);
  CHECK(status_of(port, get("/nothing-here")) == 404);
  // Bad request lines.
  CHECK(status_of(port, "GARBAGE\r\n\r\n") == 400);
  CHECK(status_of(port, "GET\r\n\r\n") == 400);
  CHECK(status_of(port, "GET / HTTP/9.9 extra\r\n\r\n") == 400);
  CHECK(status_of(port, std::string("\x16\x03\x01\x02\x00\x01\x00\x01\xfc\x03\x03", 11) + "\r\n\r\n") ==
        400);  // a TLS hello
  // A header line over the library's 8 KiB, too many header lines, a body over the limit.
  CHECK(status_of(port, get("/api/state", "X-Big: " + std::string(20000, 'a') + "\r\n")) == 400);
  std::string many;
  for (int i = 0; i < 100; ++i) many += "X-H" + std::to_string(i) + ": v\r\n";
  CHECK(status_of(port, get("/api/state", many)) == 431);
  CHECK(status_of(port, "POST /api/calibrate HTTP/1.1\r\nHost: box\r\nAuthorization: Bearer " + kToken +
                            "\r\nContent-Length: 100000\r\nConnection: close\r\n\r\n" + std::string(5000, 'x')) == 413);
  // Path traversal and names outside the take folder: 404.
  for (const char* target :
       {"/takes/../secret.bvh", "/takes/..%2fsecret.bvh", "/takes/%2e%2e/secret.bvh", "/takes//etc/passwd",
        "/takes/%2fetc%2fpasswd", "/takes/../../../../etc/passwd", "/takes/.hidden.bvh", "/takes/take-999.bvh"}) {
    CHECK_MESSAGE(status_of(port, get(target)) == 404, target);
  }
  CHECK(status_of(port, post("/api/take/delete?name=..%2fsecret.bvh", "Authorization: Bearer " + kToken + "\r\n")) ==
        404);
  CHECK(fs::exists(dir / "secret.bvh"));
  // Control: POST only, and only with the token.
  CHECK(status_of(port, get("/api/calibrate")) == 405);
  CHECK(status_of(port, post("/api/calibrate")) == 401);
  CHECK(status_of(port, post("/api/calibrate", "Authorization: Bearer wrong-token-wrong-token\r\n")) == 401);
  CHECK(status_of(port, post("/api/calibrate",
                             "Authorization: Bearer " + kToken.substr(0, kToken.size() - 1) + "\r\n")) == 401);
  CHECK(status_of(port, post("/api/calibrate", "Authorization: " + kToken + "\r\n")) == 401);
  CHECK(status_of(port, post("/api/calibrate", "Authorization: Bearer " + kToken + "\r\n")) == 200);
  // Slowloris: a request trickling in a byte at a time is dropped by the request deadline (5 s).
  {
    const int fd = connect_to(port);
    const std::string slow = "GET /api/state HTTP/1.1\r\nHost: box\r\nX-Slow: ";
    const double start = sparsecap::test::now_s();
    bool closed = false;
    for (std::size_t i = 0; i < 200 && !closed; ++i) {
      if (::send(fd, i < slow.size() ? &slow[i] : "a", 1, MSG_NOSIGNAL) != 1) closed = true;
      const std::string got = sparsecap::test::read_until_closed(fd, 0.1, &closed);
      if (!got.empty()) closed = closed || got.find("200 OK") == std::string::npos;
      CHECK(got.find("200 OK") == std::string::npos);
    }
    const double dropped_after = sparsecap::test::now_s() - start;
    ::close(fd);
    CHECK(closed);
    CHECK(dropped_after < 9.0);
    MESSAGE("slowloris dropped after " << dropped_after << " s");
  }
  // More idle clients than the server serves: the one over the limit is answered 503 at once.
  {
    std::vector<int> idle;
    for (int i = 0; i < 16; ++i) idle.push_back(connect_to(port));
    usleep(200000);
    const int over = connect_to(port);
    const std::string answer = sparsecap::test::read_until_closed(over, 2.0);
    CHECK(answer.find("503") != std::string::npos);
    ::close(over);
    for (const int fd : idle) ::close(fd);
  }
  // Capture never stopped: frames at the tracker's rate over the whole barrage.
  usleep(300000);
  const long frames1 = frames_now(port);
  const double rate = static_cast<double>(frames1 - frames0) / (sparsecap::test::now_s() - t0);
  MESSAGE("frames " << frames0 << " -> " << frames1 << " (" << rate << " Hz) while attacked");
  CHECK(rate > 40.0);  // 60 Hz on an idle machine; a stall of the loop would show as 0
  const int status = sparsecap::test::stop_program(daemon, SIGINT);
  CHECK((WIFEXITED(status) && WEXITSTATUS(status) == 0));
  (void)sparsecap::test::stop_program(emulator, SIGTERM);
  const double summary_rate = sparsecap::test::summary_value(dir / "run.log", "rate_hz");
  CHECK(summary_rate > 45.0);
  CHECK(sparsecap::test::summary_value(dir / "run.log", "calibration_requests") >=
        1);  // the authorised request arrived
  fs::remove_all(dir);
}
