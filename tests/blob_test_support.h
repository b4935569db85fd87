// Helpers of the blob suites and the blob fuzz target: aligned copies of blob bytes, the two
// neighbour searches as one call each, and
// in-place edits of a blob that keep its checksums consistent, so a test can reach the checks
// behind the checksums (the fuzz target does the same with its mutated inputs).
#pragma once

#include <cstddef>
#include <cstdint>
#include <cstring>
#include <new>
#include <span>

#include "sparsecap/core/blob_format.h"
#include "sparsecap/core/knn.h"

namespace sparsecap::test {

/// A 64-byte aligned heap copy of some bytes, at an optional offset from the alignment (to
/// test the verifier's rejection of misaligned buffers).
class AlignedBlob {
 public:
  explicit AlignedBlob(std::span<const std::byte> bytes, std::size_t misalignment = 0)
      : size_(bytes.size()), misalignment_(misalignment) {
    storage_ = static_cast<std::byte*>(::operator new (size_ + misalignment_ + 1, std::align_val_t{64}));
    if (size_ > 0) std::memcpy(storage_ + misalignment_, bytes.data(), size_);
  }
  ~AlignedBlob() { ::operator delete (storage_, std::align_val_t{64}); }
  AlignedBlob(const AlignedBlob&) = delete;
  AlignedBlob& operator=(const AlignedBlob&) = delete;

  std::byte* data() { return storage_ + misalignment_; }
  std::span<std::byte> bytes() { return {data(), size_}; }
  std::span<const std::byte> cbytes() const { return {storage_ + misalignment_, size_}; }
  std::size_t size() const { return size_; }

 private:
  std::byte* storage_ = nullptr;
  std::size_t size_ = 0;
  std::size_t misalignment_ = 0;
};

template <typename T>
T read_at(std::span<const std::byte> b, std::uint64_t offset) {
  T v;
  std::memcpy(&v, b.data() + offset, sizeof v);
  return v;
}
template <typename T>
void write_at(std::span<std::byte> b, std::uint64_t offset, const T& v) {
  std::memcpy(b.data() + offset, &v, sizeof v);
}

inline blob::FileHeader header_of(std::span<const std::byte> b) { return read_at<blob::FileHeader>(b, 0); }

/// Byte offset of the section table entry of section id, or 0 when absent (or unreadable).
inline std::uint64_t entry_offset(std::span<const std::byte> b, blob::SectionId id) {
  if (b.size() < sizeof(blob::FileHeader)) return 0;
  const blob::FileHeader h = header_of(b);
  for (std::uint32_t i = 0; i < h.section_count && i < blob::kMaxSections; ++i) {
    const std::uint64_t at = h.section_table_offset + std::uint64_t{i} * sizeof(blob::SectionEntry);
    if (at > b.size() || b.size() - at < sizeof(blob::SectionEntry)) return 0;
    if (read_at<std::uint32_t>(b, at) == static_cast<std::uint32_t>(id)) return at;
  }
  return 0;
}

inline blob::SectionEntry entry_of(std::span<const std::byte> b, blob::SectionId id) {
  return read_at<blob::SectionEntry>(b, entry_offset(b, id));
}

/// Recomputes every checksum that can be computed: each section whose range lies in the buffer,
/// the section table (when in range) and the header. Leaves everything else as it is.
inline void refresh_checksums(std::span<std::byte> b) {
  if (b.size() < sizeof(blob::FileHeader)) return;
  blob::FileHeader h = header_of(b);
  const std::uint64_t count = h.section_count <= blob::kMaxSections ? h.section_count : 0;
  const std::uint64_t table_size = count * sizeof(blob::SectionEntry);
  const bool table_ok = h.section_table_offset <= b.size() && table_size <= b.size() - h.section_table_offset;
  if (table_ok) {
    for (std::uint64_t i = 0; i < count; ++i) {
      const std::uint64_t at = h.section_table_offset + i * sizeof(blob::SectionEntry);
      blob::SectionEntry e = read_at<blob::SectionEntry>(b, at);
      if (e.offset <= b.size() && e.size <= b.size() - e.offset) {
        e.checksum = blob::blob_hash64({b.data() + e.offset, static_cast<std::size_t>(e.size)});
        write_at(b, at, e);
      }
    }
    h.section_table_checksum =
        blob::blob_hash64({b.data() + h.section_table_offset, static_cast<std::size_t>(table_size)});
  }
  write_at(b, 0, h);
  h.header_checksum = blob::blob_hash64({b.data(), offsetof(blob::FileHeader, header_checksum)});
  write_at(b, 0, h);
}

/// The out.size() nearest neighbours of q in v by the kd-tree (KnnSearchJob: exact with the
/// defaults, approximate with a leaf budget or epsilon); the job's result.
inline Result tree_neighbours(const BlobView& v, std::span<const float> q, std::span<Neighbour> out,
                              std::uint32_t max_leaves = 0, float epsilon = 0.0f, KnnStats* stats = nullptr,
                              int* out_count = nullptr) {
  KnnSearchJob job;
  job.blob = &v;
  job.query = q;
  job.k = static_cast<int>(out.size());
  job.max_leaves = max_leaves;
  job.epsilon = epsilon;
  job.out_neighbours = out;
  job.out_stats = stats;
  job.out_count = out_count;
  return job.run();
}

/// The same by scanning every row (BruteForceKnnJob), the reference of the tree search.
inline Result brute_force_neighbours(const BlobView& v, std::span<const float> q, std::span<Neighbour> out) {
  BruteForceKnnJob job;
  job.blob = &v;
  job.query = q;
  job.k = static_cast<int>(out.size());
  job.out_neighbours = out;
  return job.run();
}

}  // namespace sparsecap::test
