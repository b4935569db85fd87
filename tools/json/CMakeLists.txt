# sparsecap_tool_json: the tools' JSON outputs (eval --json, the frame and blob benches) through
# nlohmann/json (Debian's nlohmann-json3-dev), one row per line (json_rows.h). Header-only.
add_library(sparsecap_tool_json INTERFACE)
target_include_directories(sparsecap_tool_json INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_tool_json INTERFACE nlohmann_json::nlohmann_json)
