# The fake tracker: deterministic synthetic motion or fixed samples.
add_library(sparsecap_hal_fake STATIC src/fake_source.cpp)
add_library(sparsecap::hal_fake ALIAS sparsecap_hal_fake)
target_include_directories(sparsecap_hal_fake PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_hal_fake PUBLIC sparsecap::hal PRIVATE sparsecap_warnings)
target_compile_options(sparsecap_hal_fake PRIVATE -fno-exceptions)
