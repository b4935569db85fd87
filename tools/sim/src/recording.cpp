#include "sparsecap/sim/recording.h"

#include <array>
#include <charconv>
#include <fstream>

namespace sparsecap::sim {
namespace {

template <class Real>
void append_number(std::string& out, Real value) {
  std::array<char, 64> buffer{};
  const auto [end, ec] = std::to_chars(buffer.data(), buffer.data() + buffer.size(), value);
  (void)ec;  // 64 characters always suffice for the shortest form of a float or double
  out.append(buffer.data(), end);
}

}  // namespace

std::optional<tools::TextError> write_recording(const Recording& recording, std::string& out) {
  if (auto e = check_recording(recording)) return e;
  std::string text(kRecordingHeader);
  text += '\n';
  for (const RecordingStep& step : recording.steps) {
    for (const RecordingSample& s : step.samples) {
      append_number(text, step.time_s);
      text += ',';
      text += recording.sensors[static_cast<std::size_t>(s.sensor)];
      for (const float v : {s.position.x(), s.position.y(), s.position.z(), s.orientation.w(), s.orientation.x(),
                            s.orientation.y(), s.orientation.z()}) {
        text += ',';
        append_number(text, v);
      }
      text += s.tracked ? ",1\n" : ",0\n";
    }
  }
  out += text;
  return std::nullopt;
}

std::optional<tools::TextError> write_recording_file(const std::filesystem::path& path, const Recording& recording) {
  std::string text;
  if (auto e = write_recording(recording, text)) return e;
  std::ofstream file(path, std::ios::binary | std::ios::trunc);
  file.write(text.data(), static_cast<std::streamsize>(text.size()));
  file.close();
  if (!file) return tools::TextError{0, "cannot write " + path.string()};
  return std::nullopt;
}

}  // namespace sparsecap::sim
