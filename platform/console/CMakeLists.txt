# platform/console: the operator's console of `sparsecap run --http` (docs/run.md, "Console"):
# the frame loop's snapshot (ConsolePublisher), the HTTP server (cpp-httplib) and the page,
# whose files (web/) are compiled into the library.
set(sparsecap_console_web
  ${CMAKE_CURRENT_SOURCE_DIR}/web/console.html
  ${CMAKE_CURRENT_SOURCE_DIR}/web/console.css
  ${CMAKE_CURRENT_SOURCE_DIR}/web/console.js
  ${CMAKE_CURRENT_SOURCE_DIR}/web/skeleton_view.js)
string(REPLACE ";" "|" sparsecap_console_web_arg "${sparsecap_console_web}")
set(sparsecap_console_web_cpp ${CMAKE_CURRENT_BINARY_DIR}/web_files.cpp)
add_custom_command(
  OUTPUT ${sparsecap_console_web_cpp}
  COMMAND ${CMAKE_COMMAND} "-DOUTPUT=${sparsecap_console_web_cpp}" "-DFILES=${sparsecap_console_web_arg}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_web_files.cmake
  DEPENDS ${sparsecap_console_web} ${CMAKE_CURRENT_SOURCE_DIR}/cmake/embed_web_files.cmake
  COMMENT "Embedding the console's page"
  VERBATIM)

# The page's files alone (no server): the evaluation report (sparsecap-tool eval --report)
# reuses the skeleton renderer.
add_library(sparsecap_console_web STATIC ${sparsecap_console_web_cpp})
target_include_directories(sparsecap_console_web PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)

if(SPARSECAP_CONSOLE)
  add_library(sparsecap_console STATIC
    src/console_publisher.cpp
    src/console_server.cpp
    src/snapshot_json.cpp)
  add_library(sparsecap::console ALIAS sparsecap_console)
  target_include_directories(sparsecap_console PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(sparsecap_console PUBLIC sparsecap::live sparsecap_console_web PRIVATE sparsecap_httplib sparsecap_warnings)
endif()
