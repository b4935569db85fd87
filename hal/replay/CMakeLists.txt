# Replay of already-parsed tracker frames.
add_library(sparsecap_hal_replay STATIC src/frame_replay_source.cpp)
add_library(sparsecap::hal_replay ALIAS sparsecap_hal_replay)
target_include_directories(sparsecap_hal_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_hal_replay PUBLIC sparsecap::hal PRIVATE sparsecap_warnings)
target_compile_options(sparsecap_hal_replay PRIVATE -fno-exceptions)
