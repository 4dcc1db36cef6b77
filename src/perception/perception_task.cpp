#include "suturebox/perception/perception_task.hpp"

#include <algorithm>
#include <utility>

#include "suturebox/detection/network_detector.hpp"

namespace sb::perception {

PerceptionTask::PerceptionTask(hal::Clock& clock, hal::StereoCamera& camera, detect::ThreadDetector& detector,
                               detect::NetworkDetector* incremental, track::ThreadTracker& tracker,
                               rt::SafetySupervisor& supervisor, const PerceptionTaskConfig& config, int width, int height)
    : clock_(clock),
      camera_(camera),
      detector_(detector),
      incremental_(incremental),
      tracker_(tracker),
      supervisor_(supervisor),
      config_(config) {
    for (FramePair& f : frames_) {
        f.left = ImageBuffer(width, height, PixelFormat::rgb8);
        f.right = ImageBuffer(width, height, PixelFormat::rgb8);
    }
    for (int c = 0; c < 2; ++c) {
        probability_[static_cast<std::size_t>(c)] = ImageBuffer(width, height, PixelFormat::gray8);
        observed_[static_cast<std::size_t>(c)] = ImageBuffer(width, height, PixelFormat::gray8);
    }
    const auto n = static_cast<std::size_t>(2 * tracker.params().correction_points);
    predicted_left_.assign(n, 0.0f);
    predicted_right_.assign(n, 0.0f);
    model_ = std::make_unique<recon::ThreadModel>();
}

PerceptionTask::~PerceptionTask() = default;

Result<std::unique_ptr<PerceptionTask>> PerceptionTask::create(hal::Clock& clock, hal::StereoCamera& camera,
                                                               detect::ThreadDetector& detector,
                                                               track::ThreadTracker& tracker,
                                                               rt::SafetySupervisor& supervisor,
                                                               const PerceptionTaskConfig& config) {
    const hal::CameraInfo ci = camera.info();
    if (ci.width <= 0 || ci.height <= 0)
        return fail(Errc::invalid_argument, "perception task: the camera reports no image size");
    if (ci.format != PixelFormat::rgb8)
        return fail(Errc::invalid_argument, "perception task: the detector needs rgb8 images, the camera gives another format");
    if (ci.width != detector.width() || ci.height != detector.height())
        return fail(Errc::invalid_argument, "perception task: the camera's image size differs from the detector's");
    if (config.grab_timeout_ns < 0)
        return fail(Errc::invalid_argument, "perception task: grab_timeout_ns must be >= 0");
    if (config.full_batches_per_activation < 0)
        return fail(Errc::invalid_argument, "perception task: full_batches_per_activation must be >= 0");
    auto* incremental = dynamic_cast<detect::NetworkDetector*>(&detector);
    if (config.full_batches_per_activation > 0 && incremental == nullptr)
        return fail(Errc::invalid_argument,
                    "perception task: a full pass spread over activations needs a NetworkDetector (begin_full/advance_full)");
    return std::unique_ptr<PerceptionTask>(
        new PerceptionTask(clock, camera, detector, incremental, tracker, supervisor, config, ci.width, ci.height));
}

detect::DetectionView PerceptionTask::out(int camera) noexcept {
    const auto c = static_cast<std::size_t>(camera);
    return {probability_[c].view(), observed_[c].view()};
}

void PerceptionTask::count_grab(const hal::FrameMeta& meta) noexcept {
    PerceptionCounters& k = counters_;
    k.frames_lost += meta.frames_dropped;
    switch (meta.status) {
    case hal::FrameStatus::ok: ++k.frames_ok; break;
    case hal::FrameStatus::timeout: ++k.frames_timeout; break;
    case hal::FrameStatus::dropped: ++k.frames_dropped; break;
    case hal::FrameStatus::corrupt: ++k.frames_corrupt; break;
    case hal::FrameStatus::end_of_stream: ++k.frames_end_of_stream; break;
    case hal::FrameStatus::device_fault: ++k.frames_device_fault; break;
    }
}

Status PerceptionTask::run(const rt::CycleContext& cycle) noexcept {
    ++counters_.activations;
    // The camera streams every activation, into the pair perception is not
    // working on.
    FramePair& incoming = frames_[static_cast<std::size_t>(1 - held_)];
    incoming.meta = camera_.grab(incoming.left.view(), incoming.right.view(), cycle.woke + config_.grab_timeout_ns);
    supervisor_.camera_frame(incoming.meta.status, clock_.now());
    count_grab(incoming.meta);
    const bool fresh = incoming.meta.status == hal::FrameStatus::ok;

    if (pass_ != Pass::none) {
        if (fresh) ++counters_.frames_unused;
        return continue_full_pass();
    }
    if (!fresh) return {}; // counted; the supervisor judges the camera, the timeout the missing model
    held_ = 1 - held_;
    return tracker_.tracking() ? track_along() : start_full_pass();
}

Status PerceptionTask::track_along() noexcept {
    FramePair& f = frames_[static_cast<std::size_t>(held_)];
    const int n = tracker_.predicted(predicted_left_, predicted_right_);
    if (n <= 0) return start_full_pass();
    ++counters_.along_passes;
    if (auto s = detector_.detect_along(f.left.view(), {predicted_left_.data(), n}, out(0)); !s) return s;
    if (auto s = detector_.detect_along(f.right.view(), {predicted_right_.data(), n}, out(1)); !s) return s;
    report_ = tracker_.step(probability_[0].view(), probability_[1].view(), *model_);
    if (report_.state == track::TrackState::tracked) {
        ++counters_.tracked;
        deliver(f);
        return {};
    }
    // Lost on the tiles, which followed the lost model: the fresh 3D tracing
    // needs the whole frame, as at initialisation.
    has_model_ = false;
    loss_reason_ = report_.reason;
    tracker_.reset();
    pass_after_loss_ = true;
    return start_full_pass();
}

Status PerceptionTask::start_full_pass() noexcept {
    FramePair& f = frames_[static_cast<std::size_t>(held_)];
    ++counters_.full_passes;
    if (config_.full_batches_per_activation == 0) {
        if (auto s = detector_.detect_full(f.left.view(), out(0)); !s) return s;
        if (auto s = detector_.detect_full(f.right.view(), out(1)); !s) return s;
        finish_full_pass();
        return {};
    }
    if (auto s = incremental_->begin_full(f.left.view(), out(0)); !s) return s;
    pass_ = Pass::left;
    pass_batches_left_ = incremental_->full_batches();
    return continue_full_pass();
}

Status PerceptionTask::continue_full_pass() noexcept {
    int budget = config_.full_batches_per_activation;
    while (budget > 0 && pass_ != Pass::none) {
        const int batches = std::max(1, std::min(budget, pass_batches_left_));
        auto done = incremental_->advance_full(batches);
        if (!done) {
            pass_ = Pass::none;
            return fail(done.error().code, done.error().reason);
        }
        budget -= batches;
        pass_batches_left_ -= batches;
        if (!*done) continue;
        if (pass_ == Pass::left) {
            FramePair& f = frames_[static_cast<std::size_t>(held_)];
            if (auto s = incremental_->begin_full(f.right.view(), out(1)); !s) {
                pass_ = Pass::none;
                return s;
            }
            pass_ = Pass::right;
            pass_batches_left_ = incremental_->full_batches();
        } else {
            pass_ = Pass::none;
            finish_full_pass();
        }
    }
    return {};
}

void PerceptionTask::finish_full_pass() noexcept {
    FramePair& f = frames_[static_cast<std::size_t>(held_)];
    report_ = tracker_.step(probability_[0].view(), probability_[1].view(), *model_);
    const bool after_loss = std::exchange(pass_after_loss_, false);
    if (!report_.has_model()) {
        ++counters_.lost;
        has_model_ = false;
        return;
    }
    if (after_loss) {
        ++counters_.reinit;
        report_.state = track::TrackState::reinit;
        report_.reason = loss_reason_;
    } else {
        ++counters_.init;
    }
    deliver(f);
}

void PerceptionTask::deliver(const FramePair& f) noexcept {
    has_model_ = true;
    counters_.last_frame_number = f.meta.frame_number;
    counters_.last_capture = f.meta.capture_time;
    const hal::Timestamp now = clock_.now();
    if (config_.require_after_first_model && !required_) {
        supervisor_.require_perception(true, now);
        required_ = true;
    }
    supervisor_.perception_delivered(now);
    ++counters_.models_delivered;
    counters_.last_delivery = now;
}

} // namespace sb::perception
