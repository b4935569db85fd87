// libFuzzer target: the bytes of one connection to the operator's console (platform/console),
// served from memory through the same parser, limits and routes as a socket
// (ConsoleServer::serve_bytes), with a token set and a take folder that does not exist. Whatever
// arrives must be answered or dropped without a crash, a sanitizer report or a hang.
//   build/tests/fuzz_console_http -max_total_time=60 -dict=tests/fuzz/http.dict $(mktemp -d) tests/fuzz/corpus/console
// The request parser itself is Debian's compiled cpp-httplib (not instrumented here, so libFuzzer
// sees the coverage of the console's code only; ASan still checks the library's memory use).
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "sparsecap/console/console_server.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static sparsecap::console::ConsolePublisher publisher;
  static sparsecap::console::ConsoleServer server;
  static const sparsecap::console::ConsoleServerOptions options = [] {
    sparsecap::console::ConsoleServerOptions o;
    o.token = "fuzz-token-0123456789";
    o.take_folder = "/nonexistent-sparsecap-takes";
    return o;
  }();
  (void)server.serve_bytes(options, &publisher, std::string_view(reinterpret_cast<const char*>(data), size));
  return 0;
}
