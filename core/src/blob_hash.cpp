// XXH64 through Debian's libxxhash-dev, header-only (XXH_INLINE_ALL): every function is
// compiled into this file, so the core links no library (the ARM cross builds take the host's
// architecture-independent header, as they do Eigen's) and allocates nothing (the streaming
// state lives inside Hash64Stream, never XXH64_createState). xxHash reads words as little-endian
// through memcpy, so the result depends neither on alignment nor on the machine's byte order;
// the golden blobs (tests, `ctest -R golden`) hold it to the hand-written version it replaced.
#define XXH_INLINE_ALL
#include <xxhash.h>

#include <new>

#include "sparsecap/core/blob_format.h"

namespace sparsecap::blob {
namespace {

static_assert(sizeof(XXH64_state_t) <= Hash64Stream::kStateBytes, "Hash64Stream's state buffer is too small");
static_assert(alignof(XXH64_state_t) <= Hash64Stream::kStateAlign, "Hash64Stream's state buffer is misaligned");

// The buffer is aligned for the state (kStateAlign, checked above); through void* so that 32-bit
// ARM's -Wcast-align sees no cast from a byte pointer.
XXH64_state_t* state_of(std::byte* bytes) {
  return std::launder(static_cast<XXH64_state_t*>(static_cast<void*>(bytes)));
}
const XXH64_state_t* state_of(const std::byte* bytes) {
  return std::launder(static_cast<const XXH64_state_t*>(static_cast<const void*>(bytes)));
}

}  // namespace

std::uint64_t blob_hash64(std::span<const std::byte> bytes, std::uint64_t seed) {
  return XXH64(bytes.data(), bytes.size(), seed);
}

Hash64Stream::Hash64Stream(std::uint64_t seed) {
  ::new (static_cast<void*>(state_.data())) XXH64_state_t{};
  (void)XXH64_reset(state_of(state_.data()), seed);
}

void Hash64Stream::update(std::span<const std::byte> bytes) {
  if (bytes.empty()) return;
  (void)XXH64_update(state_of(state_.data()), bytes.data(), bytes.size());
}

std::uint64_t Hash64Stream::digest() const { return XXH64_digest(state_of(state_.data())); }

const char* section_name(std::uint32_t id, std::span<char, 5> out) {
  for (int i = 0; i < 4; ++i) {
    const auto c = static_cast<char>((id >> (8 * i)) & 0xffu);
    out[static_cast<std::size_t>(i)] = (c >= 0x20 && c < 0x7f) ? c : '?';
  }
  out[4] = '\0';
  return out.data();
}

int known_section_index(std::uint32_t id) {
  for (int i = 0; i < kKnownSectionCount; ++i) {
    if (static_cast<std::uint32_t>(kKnownSections[static_cast<std::size_t>(i)]) == id) return i;
  }
  return -1;
}

}  // namespace sparsecap::blob
