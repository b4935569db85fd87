// XXH64, written from its public specification (github.com/Cyan4973/xxHash, doc/xxhash_spec.md):
// four 64-bit lanes over 32-byte stripes, then the tail in 8-, 4- and 1-byte steps, then the
// avalanche. Words are read as little-endian values through memcpy, so the result depends
// neither on alignment nor on the machine's byte order.
#include <algorithm>
#include <bit>
#include <cstring>

#include "sparsecap/core/blob_format.h"

namespace sparsecap::blob {
namespace {

constexpr std::uint64_t kPrime1 = 0x9E3779B185EBCA87ull;
constexpr std::uint64_t kPrime2 = 0xC2B2AE3D27D4EB4Full;
constexpr std::uint64_t kPrime3 = 0x165667B19E3779F9ull;
constexpr std::uint64_t kPrime4 = 0x85EBCA77C2B2AE63ull;
constexpr std::uint64_t kPrime5 = 0x27D4EB2F165667C5ull;

inline std::uint64_t read64(const std::byte* p) {
  std::uint64_t v;
  std::memcpy(&v, p, sizeof v);
  if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap64(v);
  return v;
}
inline std::uint32_t read32(const std::byte* p) {
  std::uint32_t v;
  std::memcpy(&v, p, sizeof v);
  if constexpr (std::endian::native == std::endian::big) v = __builtin_bswap32(v);
  return v;
}

inline std::uint64_t mix_round(std::uint64_t acc, std::uint64_t input) {
  acc += input * kPrime2;
  acc = std::rotl(acc, 31);
  return acc * kPrime1;
}

inline std::uint64_t merge_round(std::uint64_t acc, std::uint64_t lane) {
  acc ^= mix_round(0, lane);
  return acc * kPrime1 + kPrime4;
}

inline void initial_lanes(std::uint64_t seed, std::array<std::uint64_t, 4>& lanes) {
  lanes[0] = seed + kPrime1 + kPrime2;
  lanes[1] = seed + kPrime2;
  lanes[2] = seed;
  lanes[3] = seed - kPrime1;
}

// Consumes whole 32-byte stripes; returns the bytes consumed.
inline std::size_t consume_stripes(std::array<std::uint64_t, 4>& lanes, const std::byte* p,
                                   std::size_t size) {
  std::uint64_t v0 = lanes[0], v1 = lanes[1], v2 = lanes[2], v3 = lanes[3];
  std::size_t done = 0;
  for (; size - done >= 32; done += 32) {
    v0 = mix_round(v0, read64(p + done));
    v1 = mix_round(v1, read64(p + done + 8));
    v2 = mix_round(v2, read64(p + done + 16));
    v3 = mix_round(v3, read64(p + done + 24));
  }
  lanes = {v0, v1, v2, v3};
  return done;
}

std::uint64_t finish(const std::array<std::uint64_t, 4>& lanes, bool had_stripes, std::uint64_t seed,
                     std::uint64_t total, const std::byte* tail, std::size_t tail_size) {
  std::uint64_t h;
  if (had_stripes) {
    h = std::rotl(lanes[0], 1) + std::rotl(lanes[1], 7) + std::rotl(lanes[2], 12) +
        std::rotl(lanes[3], 18);
    for (const std::uint64_t lane : lanes) h = merge_round(h, lane);
  } else {
    h = seed + kPrime5;
  }
  h += total;
  std::size_t i = 0;
  for (; tail_size - i >= 8; i += 8) {
    h ^= mix_round(0, read64(tail + i));
    h = std::rotl(h, 27) * kPrime1 + kPrime4;
  }
  if (tail_size - i >= 4) {
    h ^= static_cast<std::uint64_t>(read32(tail + i)) * kPrime1;
    h = std::rotl(h, 23) * kPrime2 + kPrime3;
    i += 4;
  }
  for (; i < tail_size; ++i) {
    h ^= static_cast<std::uint64_t>(std::to_integer<std::uint8_t>(tail[i])) * kPrime5;
    h = std::rotl(h, 11) * kPrime1;
  }
  h ^= h >> 33;
  h *= kPrime2;
  h ^= h >> 29;
  h *= kPrime3;
  h ^= h >> 32;
  return h;
}

}  // namespace

std::uint64_t blob_hash64(std::span<const std::byte> bytes, std::uint64_t seed) {
  std::array<std::uint64_t, 4> lanes;
  initial_lanes(seed, lanes);
  const std::size_t done = consume_stripes(lanes, bytes.data(), bytes.size());
  return finish(lanes, bytes.size() >= 32, seed, bytes.size(), bytes.data() + done, bytes.size() - done);
}

Hash64Stream::Hash64Stream(std::uint64_t seed) : seed_(seed) { initial_lanes(seed, lanes_); }

void Hash64Stream::update(std::span<const std::byte> bytes) {
  if (bytes.empty()) return;
  const std::byte* p = bytes.data();
  std::size_t size = bytes.size();
  total_ += size;
  if (pending_size_ > 0) {
    const std::size_t take = std::min<std::size_t>(32 - pending_size_, size);
    std::memcpy(pending_.data() + pending_size_, p, take);
    pending_size_ += static_cast<std::uint32_t>(take);
    p += take;
    size -= take;
    if (pending_size_ < 32) return;
    consume_stripes(lanes_, pending_.data(), 32);
    pending_size_ = 0;
  }
  const std::size_t done = consume_stripes(lanes_, p, size);
  if (size > done) {
    std::memcpy(pending_.data(), p + done, size - done);
    pending_size_ = static_cast<std::uint32_t>(size - done);
  }
}

std::uint64_t Hash64Stream::digest() const {
  return finish(lanes_, total_ >= 32, seed_, total_, pending_.data(), pending_size_);
}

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
