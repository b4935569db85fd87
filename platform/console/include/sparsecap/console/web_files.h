// The console's page (platform/console/web), compiled into the binary by CMake
// (cmake/embed_web_files.cmake): no file is read at run time, nothing comes from a CDN.
#pragma once

#include <cstddef>
#include <span>

namespace sparsecap::console {

struct WebFile {
  const char* name;  ///< "console.html", "console.js", ...
  const char* type;  ///< its Content-Type
  const unsigned char* data;
  std::size_t size;
};

/// Every file of the page.
std::span<const WebFile> web_files();

}  // namespace sparsecap::console
