#include "sparsecap/live/live_calibration.h"

#include <cmath>
#include <cstdio>
#include <system_error>

namespace sparsecap::live {

void LiveCalibration::init(TPoseDetector* detector, const SensorSet* set, double countdown_s) {
  detector_ = detector;
  set_ = set;
  countdown_s_ = std::isfinite(countdown_s) && countdown_s > 0.0 ? countdown_s : 0.0;
  number_ = 0;
  pending_ = false;
  failure_ = {};
  requests_ = failures_ = 0;
}

bool LiveCalibration::request(double now_s) {
  if (detector_ == nullptr || pending_) return false;
  const double end = now_s + countdown_s_;
  if (detector_->request_calibration(end) != Result::ok) return false;
  pending_ = true;
  countdown_end_s_ = end;
  ++requests_;
  return true;
}

double LiveCalibration::countdown_left_s(double now_s) const {
  return pending_ && now_s < countdown_end_s_ ? countdown_end_s_ - now_s : 0.0;
}

LiveCalibration::Event LiveCalibration::on_frame(const TrackerFrame& frame) {
  if (detector_ == nullptr || (active() && !pending_)) return Event::none;
  (void)detector_->feed(frame.time_s, {frame.samples.data(), static_cast<std::size_t>(frame.sensor_count)});
  if (detector_->state() == TPoseState::kCalibrated) {
    calibration_ = detector_->calibration();
    ++number_;
    made_at_s_ = frame.time_s;
    pending_ = false;
    failure_ = {};
    return Event::calibrated;
  }
  if (pending_ && !detector_->calibration_requested()) {
    // Past the wait without a hold: the detector watches for hands-free holds again, which
    // matters only while no calibration is active (else it is no longer fed).
    pending_ = false;
    failure_ = detector_->best_check();
    if (failure_.rejection == TPoseRejection::kNone) failure_.rejection = TPoseRejection::kNoHoldAtRequest;
    ++failures_;
    return Event::request_failed;
  }
  return Event::none;
}

std::string TakeNames::init(const std::string& record) {
  std::error_code e;
  folder_ = !record.empty() && (record.back() == '/' || std::filesystem::is_directory(record, e));
  base_ = record;
  first_ = 1;
  if (!folder_) return "";
  std::filesystem::create_directories(base_, e);
  if (!std::filesystem::is_directory(base_, e)) return record + ": not a folder that can be created";
  // Number on after the highest take-NNN.bvh there.
  for (const std::filesystem::directory_entry& entry : std::filesystem::directory_iterator(base_, e)) {
    const std::string name = entry.path().filename().string();
    int n = 0;
    char tail = 0;
    if (name.size() > 9 && name.rfind("take-", 0) == 0 && std::sscanf(name.c_str(), "take-%d.bv%c", &n, &tail) == 2 &&
        tail == 'h' && name.size() == name.find(".bvh") + 4 && n >= first_) {
      first_ = n + 1;
    }
  }
  return "";
}

std::string TakeNames::path(int n) const {
  char number[32];
  if (folder_) {
    std::snprintf(number, sizeof number, "take-%03d.bvh", first_ + n - 1);
    return (base_ / number).string();
  }
  if (n <= 1) return base_.string();
  std::snprintf(number, sizeof number, "-%03d", n);
  std::filesystem::path p = base_;
  p.replace_filename(base_.stem().string() + number + base_.extension().string());
  return p.string();
}

}  // namespace sparsecap::live
