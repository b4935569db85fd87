# Cross build for 32-bit ARM boards (ARMv7 hard-float) with Debian's g++-arm-linux-gnueabihf
# and multiarch libraries (libserialport-dev:armhf). Tests can run under qemu-arm.
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(SPARSECAP_TRIPLET arm-linux-gnueabihf)
include(${CMAKE_CURRENT_LIST_DIR}/debian-multiarch.cmake)
set(CMAKE_CROSSCOMPILING_EMULATOR qemu-arm -L /usr/${SPARSECAP_TRIPLET})
