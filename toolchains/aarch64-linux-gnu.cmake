# Cross build for 64-bit ARM boards with Debian's g++-aarch64-linux-gnu and multiarch
# libraries (libserialport-dev:arm64). Tests run under qemu-aarch64 through
# CMAKE_CROSSCOMPILING_EMULATOR, so plain `ctest` works on the host.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(SPARSECAP_TRIPLET aarch64-linux-gnu)
include(${CMAKE_CURRENT_LIST_DIR}/debian-multiarch.cmake)
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-aarch64 -L /usr/${SPARSECAP_TRIPLET})
