# The fake tracker: deterministic synthetic motion or fixed samples.
sparsecap_add_library(sparsecap_hal_fake ALIAS sparsecap::hal_fake NO_EXCEPTIONS
  SOURCES
    src/fake_source.cpp
  PUBLIC sparsecap::hal)
