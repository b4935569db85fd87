// sparsecap-tool inspect BLOB: header, sections (with checksum status), counts, sensors and
// clips of a motion database blob. The file is verified first (docs/blob-format.md); a bad blob
// prints the verifier's message, then whatever of the header and section table can be read
// safely, and exits with status 1.
#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <memory>
#include <string>

#include "commands.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/platform/mapped_file.h"
#include "sparsecap/tools/blob_retargeting.h"

namespace sparsecap::cli {
namespace {

struct InspectArgs {
  std::string path;
  int clips = 20;
  bool structure = false;
};

std::string name_of(std::uint32_t id) {
  char text[5];
  return blob::section_name(id, text);
}

bool in_range(std::size_t size, std::uint64_t offset, std::uint64_t length) {
  return length <= size && offset <= size - length;
}

/// Header and section table, each field read with bounds checks (the blob may be bad).
void print_layout(std::span<const std::byte> bytes) {
  if (bytes.size() < sizeof(blob::FileHeader)) return;
  blob::FileHeader h;
  std::memcpy(&h, bytes.data(), sizeof h);
  const bool magic = std::memcmp(h.magic.data(), blob::kMagic.data(), blob::kMagic.size()) == 0;
  const std::uint64_t header_hash = blob::blob_hash64(bytes.first(offsetof(blob::FileHeader, header_checksum)));
  std::printf("header: magic %s, format %u.%u, byte order %s, float %u B, index %u B, file size %" PRIu64
              " B, %u sections, source hash 0x%016" PRIx64 ", header checksum %s\n",
              magic ? "ok" : "BAD", h.format_major, h.format_minor,
              h.endian_marker == blob::kEndianMarker ? "little-endian" : "FOREIGN", h.size_of_float, h.size_of_index,
              h.file_size, h.section_count, h.source_hash, header_hash == h.header_checksum ? "ok" : "BAD");
  const std::uint64_t count = h.section_count <= blob::kMaxSections ? h.section_count : 0;
  if (!in_range(bytes.size(), h.section_table_offset, count * sizeof(blob::SectionEntry))) {
    std::printf("section table: out of range\n");
    return;
  }
  const std::uint64_t table_hash =
      blob::blob_hash64(bytes.subspan(h.section_table_offset, count * sizeof(blob::SectionEntry)));
  std::printf("section table at %" PRIu64 ", checksum %s\n", h.section_table_offset,
              table_hash == h.section_table_checksum ? "ok" : "BAD");
  std::printf("  %-4s  %12s  %12s  %10s  %6s  %s\n", "id", "offset", "size", "count", "elem", "checksum");
  for (std::uint64_t i = 0; i < count; ++i) {
    blob::SectionEntry e;
    std::memcpy(&e, bytes.data() + h.section_table_offset + i * sizeof e, sizeof e);
    const char* status = "out of range";
    if (in_range(bytes.size(), e.offset, e.size)) {
      status = blob::blob_hash64(bytes.subspan(static_cast<std::size_t>(e.offset), static_cast<std::size_t>(e.size))) ==
                       e.checksum
                   ? "ok"
                   : "BAD";
    }
    std::printf("  %-4s  %12" PRIu64 "  %12" PRIu64 "  %10" PRIu64 "  %6u  %s%s%s\n", name_of(e.id).c_str(), e.offset,
                e.size, e.element_count, e.element_size, status,
                blob::known_section_index(e.id) < 0 ? " (unknown kind)" : "",
                (e.flags & blob::kSectionFlagRequired) != 0 ? "" : " (optional)");
  }
}

void print_contents(const BlobView& v, int clips) {
  const blob::DatabaseInfo& in = v.info();
  std::printf("poses: %u in %u clips; %u joints, %u animated (%u bytes per pose record); %s calibration pose\n",
              in.pose_count, in.clip_count, in.joint_count, in.animated_joint_count, v.pose_record_size(),
              v.has_calibration_pose() ? "with" : "without");
  if (v.has_calibration_pose()) {
    static const char* const kSources[] = {
        "a clip's T-pose frame", "a given frame (bake --tpose-from)", "the skeleton's rest pose (a T-pose)",
        "synthesised from the skeleton (arms horizontal, palms down, legs straight)"};
    const std::uint32_t source = (in.flags & blob::kInfoFlagCalibrationSourceMask) >> blob::kInfoCalibrationSourceShift;
    std::printf("calibration T-pose: %s\n", kSources[source]);
  }
  std::fputs(tools::describe_retargeting(v, clips <= 0 ? 0 : static_cast<std::size_t>(clips)).c_str(), stdout);
  std::printf(
      "features: D = %u (rows of %u floats); PCA d = %u keeps %.1f%% of the variance (total %.4g); tree splits on m = "
      "%u\n",
      in.feature_dimension, in.feature_stride, in.pca_dimension, 100.0 * in.explained_variance, in.total_variance,
      in.tree_dimension);
  std::printf("kd-tree: %u nodes, %u leaves, depth %u, at most %u points per leaf\n", in.node_count, in.leaf_count,
              in.tree_depth, in.max_leaf_size);
  std::printf("bytes per pose: %.1f\n", static_cast<double>(v.bytes().size()) / in.pose_count);
  const blob::SensorSetRecord& s = v.sensor_set_record();
  std::printf("sensors:");
  for (std::uint32_t i = 0; i < s.sensor_count; ++i) {
    const blob::SensorRecord& r = s.sensors[i];
    std::printf(" %s=%s", r.name.data(), v.joints()[static_cast<std::size_t>(r.joint)].name.data());
  }
  std::printf("; weights c_p %.3g c_q %.3g c_v %.3g c_w %.3g c_d %.3g c_e %.3g\n", s.weights[0], s.weights[1],
              s.weights[2], s.weights[3], s.weights[4], s.weights[5]);
  if (v.unknown_section_count() > 0) {
    std::printf("note: %d section(s) of a newer minor version were skipped\n", v.unknown_section_count());
  }
  const std::size_t shown = clips <= 0 ? v.clips().size() : std::min(v.clips().size(), static_cast<std::size_t>(clips));
  std::printf("clips (%zu of %zu):\n  %-44s  %9s  %9s  %8s  %8s\n", shown, v.clips().size(), "name", "first", "poses",
              "rate Hz", "src frame");
  for (std::size_t i = 0; i < shown; ++i) {
    const blob::ClipRecord& c = v.clips()[i];
    std::printf("  %-44s  %9u  %9u  %8.2f  %8u\n", c.name.data(), c.first_pose, c.pose_count,
                static_cast<double>(c.rate_hz), c.source_frame_offset);
  }
}

int run_inspect(const InspectArgs& a) {
  platform::MappedFile file;
  const Result mapped = file.open(a.path.c_str());
  if (failed(mapped)) {
    std::fprintf(stderr, "sparsecap-tool inspect: %s: %s\n", a.path.c_str(), file.error_message());
    return 1;
  }
  const std::span<const std::byte> bytes = file.bytes();
  std::printf("blob %s: %zu bytes\n", a.path.c_str(), bytes.size());
  BlobView view;
  BlobErrorDetail error;
  const BlobVerifyLevel level = a.structure ? BlobVerifyLevel::kStructure : BlobVerifyLevel::kFull;
  const Result verified = verify_blob(bytes, level, &view, &error);
  print_layout(bytes);
  if (failed(verified)) {
    char text[512];
    format_blob_error(error, text);
    std::printf("verification (%s): FAILED\n", a.structure ? "structure" : "full");
    std::fprintf(stderr, "sparsecap-tool inspect: %s: %s\n", a.path.c_str(), text);
    return 1;
  }
  print_contents(view, a.clips);
  std::printf("verification (%s): ok\n", a.structure ? "structure" : "full");
  return 0;
}

}  // namespace

void add_inspect_command(CLI::App& app, int& exit_status) {
  auto args = std::make_shared<InspectArgs>();
  CLI::App* cmd =
      app.add_subcommand("inspect", "Verify a motion database blob and print its header, sections, counts and clips");
  cmd->add_option("blob", args->path, "Blob file")->required();
  cmd->add_option("--clips", args->clips, "Clips to list (0: all)");
  cmd->add_flag("--structure", args->structure,
                "Verify at the structure level only (skips the bulk arrays' checksums)");
  cmd->callback([args, &exit_status] { exit_status = run_inspect(*args); });
}

}  // namespace sparsecap::cli
