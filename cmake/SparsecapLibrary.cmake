# sparsecap_add_library(<name> [ALIAS <alias>] [NO_EXCEPTIONS] SOURCES <file>...
#                       [PUBLIC <dependency>...] [PRIVATE <dependency>...])
# One static library of sparsecap's own: its sources, <folder>/include as its public include
# directory, the given dependencies plus sparsecap_warnings (private), and -fno-exceptions for
# the libraries that promise never to throw (core, hal, the board side of platform).
function(sparsecap_add_library name)
  cmake_parse_arguments(PARSE_ARGV 1 arg "NO_EXCEPTIONS" "ALIAS" "SOURCES;PUBLIC;PRIVATE")
  if(arg_UNPARSED_ARGUMENTS OR NOT arg_SOURCES)
    message(FATAL_ERROR "sparsecap_add_library(${name}): needs SOURCES; unexpected: ${arg_UNPARSED_ARGUMENTS}")
  endif()
  add_library(${name} STATIC ${arg_SOURCES})
  if(arg_ALIAS)
    add_library(${arg_ALIAS} ALIAS ${name})
  endif()
  target_include_directories(${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  if(arg_PUBLIC)
    target_link_libraries(${name} PUBLIC ${arg_PUBLIC})
  endif()
  target_link_libraries(${name} PRIVATE ${arg_PRIVATE} sparsecap_warnings)
  if(arg_NO_EXCEPTIONS)
    target_compile_options(${name} PRIVATE -fno-exceptions)
  endif()
endfunction()
