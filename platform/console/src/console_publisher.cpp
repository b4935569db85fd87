#include "sparsecap/console/console_publisher.h"

#include <cmath>
#include <cstdio>
#include <cstring>
#include <span>

#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/core/tracker_sample.h"
#include "sparsecap/live/capture_daemon.h"
#include "sparsecap/live/status_line.h"

namespace sparsecap::console {
namespace {

template <std::size_t N>
void copy_text(std::array<char, N>* out, const char* text) {
  std::snprintf(out->data(), N, "%s", text != nullptr ? text : "");
}

/// The file name part of a path.
const char* file_name(const char* path) {
  const char* slash = std::strrchr(path, '/');
  return slash != nullptr ? slash + 1 : path;
}

constexpr double kNoiseTauS = 0.5;
constexpr double kRateWindowS = 1.0;

}  // namespace

live::DaemonRequests ConsolePublisher::take_requests() noexcept {
  live::DaemonRequests r;
  r.calibrate = calibrate_.exchange(false, std::memory_order_relaxed);
  r.start_take = start_take_.exchange(false, std::memory_order_relaxed);
  r.stop_take = stop_take_.exchange(false, std::memory_order_relaxed);
  return r;
}

void ConsolePublisher::track_frame(const live::DaemonView& view) {
  const TrackerFrame& f = view.frame->frame;
  for (int i = 0; i < f.sensor_count && i < kMaxSensors; ++i) {
    const TrackerSample& sample = f.samples[static_cast<std::size_t>(i)];
    SensorTrack& t = sensors_[static_cast<std::size_t>(i)];
    if (!sample.tracked) {
      if (t.was_tracked) ++t.dropouts;
      t.was_tracked = false;
      t.have_previous = t.have_two = false;  // the next difference spans no gap
      continue;
    }
    t.was_tracked = true;
    const std::array<float, 3> p{sample.position.x(), sample.position.y(), sample.position.z()};
    const double dt = t.last_tracked_s >= 0.0 ? f.time_s - t.last_tracked_s : 0.0;
    if (t.have_two) {
      double square = 0.0;
      for (int a = 0; a < 3; ++a) {
        const double d = static_cast<double>(p[a]) - 2.0 * t.p1[a] + t.p2[a];
        square += d * d;
      }
      const double w = dt > 0.0 ? 1.0 - std::exp(-dt / kNoiseTauS) : 0.0;
      // Per axis: the second difference of white noise has variance 6 sigma^2; RMS over 3 axes.
      t.mean_square += w * (square / 18.0 - t.mean_square);
    }
    t.have_two = t.have_previous;
    t.p2 = t.p1;
    t.p1 = p;
    t.have_previous = true;
    t.last_tracked_s = f.time_s;
    t.times[static_cast<std::size_t>(t.next)] = f.time_s;
    t.next = (t.next + 1) % static_cast<int>(t.times.size());
    if (t.stored < static_cast<int>(t.times.size())) ++t.stored;
  }
}

void ConsolePublisher::on_loop(const live::DaemonView& view) noexcept {
  if (view.frame != nullptr) track_frame(view);
  const live::LiveCalibration& cal = *view.calibration;
  const bool calibration_changed = cal.number() != last_calibration_;
  if (calibration_changed) {
    last_calibration_ = cal.number();
    for (SensorTrack& t : sensors_) t.noise_at_calibration_m = std::sqrt(t.mean_square);
  }
  const bool take_changed = view.take.recording != last_recording_;
  last_recording_ = view.take.recording;
  if (!calibration_changed && !take_changed && last_publish_s_ >= 0.0 &&
      view.now_s - last_publish_s_ < 1.0 / kPublishHz)
    return;
  // Rate and latency over windows of about a second.
  const live::RunCounters& c = *view.counters;
  if (window_start_s_ < 0.0) {
    window_start_s_ = view.now_s;
    window_received_ = c.received;
    window_latency_s_ = c.latency_sum_s;
  } else if (view.now_s - window_start_s_ >= kRateWindowS) {
    const double frames = static_cast<double>(c.received - window_received_);
    rate_hz_ = frames / (view.now_s - window_start_s_);
    latency_ms_ = frames > 0.0 ? 1e3 * (c.latency_sum_s - window_latency_s_) / frames : 0.0;
    window_start_s_ = view.now_s;
    window_received_ = c.received;
    window_latency_s_ = c.latency_sum_s;
  }
  last_publish_s_ = view.now_s;
  ConsoleSnapshot& s = buffer_.back();
  fill(view, &s);
  s.sequence = ++published_;
  buffer_.publish();
}

void ConsolePublisher::fill(const live::DaemonView& view, ConsoleSnapshot* s) {
  const live::RunCounters& c = *view.counters;
  const hal::SourceStats& st = *view.source_stats;
  const live::LiveCalibration& cal = *view.calibration;
  const TPoseDetector& detector = cal.detector();
  s->time_s = view.now_s - view.start_s;
  copy_text(&s->source_state, hal::describe(view.source_state));
  s->rate_hz = static_cast<float>(rate_hz_);
  s->latency_ms = static_cast<float>(latency_ms_);
  s->bringups = st.bringups;
  s->reconnects = st.reconnects;
  s->watchdog_resets = st.watchdog_resets;
  s->link_losses = st.link_losses;
  s->bytes_received = st.bytes_received;
  s->parse_errors = st.rejected;
  s->resyncs = st.resyncs;
  s->received = c.received;
  s->reconstructed = c.reconstructed;
  s->incomplete = st.frames_incomplete;
  s->implausible = c.implausible_samples;

  // Calibration: the state, the failing check now, the hold, the active calibration's quality.
  const double countdown = cal.countdown_left_s(view.now_s);
  const bool holding = detector.state() == TPoseState::kHolding;
  const char* state = cal.pending()  ? (countdown > 0.0 ? "countdown"
                                        : holding       ? "holding"
                                                        : "requested")
                      : cal.active() ? "calibrated"
                      : holding      ? "holding"
                                     : "waiting";
  copy_text(&s->calibration_state, state);
  live::StatusLine::format_calibration(view.now_s, cal, "", s->calibration_text);
  s->refusal[0] = '\0';
  if ((cal.pending() || !cal.active()) && !holding && countdown <= 0.0) {
    const TPoseCheck& check =
        detector.last_check().rejection != TPoseRejection::kNone ? detector.last_check() : detector.best_check();
    if (check.rejection != TPoseRejection::kNone)
      (void)format_check(check, cal.sensor_set(), s->refusal);
    else
      copy_text(&s->refusal, describe(detector.last_rejection()));
  } else if (!cal.pending() && cal.failure().rejection != TPoseRejection::kNone) {
    (void)format_check(cal.failure(), cal.sensor_set(), s->refusal);
  }
  s->hold_progress = holding ? detector.hold_progress() : cal.active() && !cal.pending() ? 1.0f : 0.0f;
  s->countdown_left_s = static_cast<float>(countdown);
  s->calibration_number = cal.number();
  s->calibration_requests = cal.requests();
  s->calibration_failures = cal.failures();
  if (cal.active()) {
    const CalibrationQuality& q = detector.quality();
    s->scale = cal.calibration().scale;
    s->rms_offset_cm = 100.0f * q.rms_offset_translation_m;
    s->max_offset_cm = 100.0f * q.max_offset_translation_m;
    s->rms_offset_deg = static_cast<float>(q.rms_offset_rotation_rad * 180.0 / 3.14159265358979);
    s->offset_cost = q.offset_cost;
    s->position_spread_mm = 1e3f * q.position_spread_m;
    s->scale_spread = q.scale_spread;
    s->pivot_residual_mm = 1e3f * q.pivot_axis_residual_m;
    s->arm_pivots = q.arm_pivots;
    copy_text(&s->arms_down_note, q.arms_down_note);
  }

  // The pose in the room's metres.
  s->pose_valid = false;
  s->joint_count = 0;
  if (view.pose != nullptr && view.skeleton != nullptr) {
    ForwardKinematicsJob fk{view.skeleton, view.pose, std::span<Transform>(world_)};
    if (fk.run() == Result::ok) {
      s->pose_valid = true;
      s->joint_count = view.skeleton->joint_count();
      for (int j = 0; j < s->joint_count; ++j) {
        const Vec3& p = world_[static_cast<std::size_t>(j)].translation;
        s->joints[static_cast<std::size_t>(j)] = {p.x(), p.y(), p.z()};
        s->parents[static_cast<std::size_t>(j)] = static_cast<std::int16_t>(view.skeleton->parent(j));
      }
    }
  }
  // The trackers: where they measure, in the model frame (before calibration only turned into
  // model axes, without the room's offset).
  const SensorSet& set = cal.sensor_set();
  s->sensor_count = set.count;
  const TrackerFrame* f = view.frame != nullptr ? &view.frame->frame : nullptr;
  for (int i = 0; i < set.count; ++i) {
    SensorSnapshot& out = s->sensors[static_cast<std::size_t>(i)];
    const SensorTrack& t = sensors_[static_cast<std::size_t>(i)];
    out.name = set.sensors[static_cast<std::size_t>(i)].name;
    out.tracked = t.was_tracked;
    out.age_s = t.last_tracked_s >= 0.0 ? static_cast<float>(view.now_s - t.last_tracked_s) : -1.0f;
    int recent = 0;
    for (int k = 0; k < t.stored; ++k)
      recent += view.now_s - t.times[static_cast<std::size_t>(k)] <= kRateWindowS ? 1 : 0;
    out.rate_hz = static_cast<float>(recent / kRateWindowS);
    out.noise_mm = static_cast<float>(1e3 * std::sqrt(t.mean_square));
    out.noise_at_calibration_mm = cal.active() ? static_cast<float>(1e3 * t.noise_at_calibration_m) : -1.0f;
    out.dropouts = t.dropouts;
    if (f != nullptr && i < f->sensor_count) {
      const Vec3& p = f->samples[static_cast<std::size_t>(i)].position;
      const Vec3 m =
          cal.active() ? Vec3(cal.calibration().model_from_tracker * p) : Vec3(is900_from_model_axes().conjugate() * p);
      out.position = {m.x(), m.y(), m.z()};
    }
  }

  // Takes and VMC.
  s->record_enabled = view.take.enabled;
  s->recording = view.take.recording;
  s->record_failing = c.record_failing;
  s->record_errno = c.record_errno;
  copy_text(&s->take_name, view.take.recording ? file_name(view.take.path) : "");
  s->take_frames = view.take.frames;
  s->take_duration_s = view.take.recording && view.take.started_s > 0.0 ? view.now_s - view.take.started_s : 0.0;
  s->takes = c.takes;
  s->recorded = c.recorded;
  s->record_errors = c.record_errors;
  copy_text(&s->vmc_target, view.vmc_target);
  s->streamed = c.streamed;
  s->streamed_poses = c.streamed_poses;
  s->stream_errors = c.stream_errors;
}

}  // namespace sparsecap::console
