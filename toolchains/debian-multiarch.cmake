# Shared part of the Debian cross toolchains: compilers named by SPARSECAP_TRIPLET, target
# libraries from the multiarch folders (/usr/lib/<triplet>), header-only dependencies (Eigen,
# nanoflann, doctest, CLI11) from the host's /usr/include and /usr/share CMake configs.
set(CMAKE_C_COMPILER ${SPARSECAP_TRIPLET}-gcc)
set(CMAKE_CXX_COMPILER ${SPARSECAP_TRIPLET}-g++)
set(CMAKE_LIBRARY_ARCHITECTURE ${SPARSECAP_TRIPLET})
set(CMAKE_FIND_ROOT_PATH /usr/${SPARSECAP_TRIPLET})
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
# Libraries: the target's own (multiarch /usr/lib/<triplet> and /usr/<triplet>), never the host's.
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE BOTH)
set(CMAKE_FIND_ROOT_PATH_MODE_PACKAGE BOTH)
set(CMAKE_IGNORE_PATH /usr/lib/x86_64-linux-gnu /lib/x86_64-linux-gnu)
