#pragma once
// PerceptionTask: the perception rate group's task (issue 7): modules 1-4
// inside the fixed-rate loop, at the camera's rate.
//
// Each activation:
//   1. grabs a stereo pair from the StereoCamera HAL into one of two buffer
//      pairs (the camera keeps streaming while a full pass works on the
//      other), waiting at most grab_timeout_ns past the wake-up; every
//      outcome (hal::FrameStatus) is counted and passed to the supervisor's
//      camera_frame, which latches the stop on a device fault or too many
//      failed grabs in a row; a frame that is not `ok` is never used;
//   2. tracking: the detector on its tile budget along the tracker's
//      predicted projection (detect_along, both images), then the tracker's
//      step (module 4); when tracking is lost on those tiles (reinit or
//      lost), the tracker is reset and the same frame is detected again on
//      the full frame, as `suturebox track` does (the tiles followed the
//      lost model);
//   3. not initialised: a full-frame pass (both images) followed by the
//      tracker's step, which initialises with a fresh 3D tracing
//      (StereoThreadTracing, module 3). With a NetworkDetector the pass may
//      be spread over activations (full_batches_per_activation forwards per
//      activation, begin_full / advance_full); good frames grabbed meanwhile
//      are counted as unused;
//   4. a step with a model is reported to the SafetySupervisor
//      (perception_delivered); from the first model on, perception is
//      required (require_perception), so a perception that stops delivering
//      trips the supervisor's perception timeout.
//
// A detector error is returned (the loop reports it, the supervisor latches
// loop_task_error); a frame without a model is not an error: the timeout
// decides. create() allocates everything (buffers, the predicted
// polylines, the model); run() does not touch the heap (OpenCV dnn's
// forward allocations are served by the process's allocation pool, see
// network_detector.hpp) and its cost is bounded by the detector's tile
// budget, the tracker's caps and the grab's deadline.
#include <array>
#include <cstdint>
#include <memory>
#include <vector>

#include "suturebox/core/image.hpp"
#include "suturebox/core/result.hpp"
#include "suturebox/detection/detector.hpp"
#include "suturebox/hal/clock.hpp"
#include "suturebox/hal/stereo_camera.hpp"
#include "suturebox/reconstruction/thread_reconstructor.hpp"
#include "suturebox/runtime/fixed_rate_loop.hpp"
#include "suturebox/runtime/safety_supervisor.hpp"
#include "suturebox/tracking/thread_tracker.hpp"

namespace sb::detect {
class NetworkDetector;
}

namespace sb::perception {

struct PerceptionTaskConfig {
    /// The grab waits at most until the activation's wake-up plus this.
    std::int64_t grab_timeout_ns = 5'000'000;
    /// Forwards (batches) of a full pass per activation, both images
    /// together; 0: the whole pass in the activation that grabbed the frame.
    /// > 0 needs a NetworkDetector (begin_full / advance_full).
    int full_batches_per_activation = 0;
    /// From the first model on, perception is required (the supervisor's
    /// timeout runs). false: the caller (the state machine) decides.
    bool require_after_first_model = true;
};

/// What the task did; read between runs (lockstep) or after the loop stopped.
struct PerceptionCounters {
    std::uint64_t activations = 0;
    // Grabs by outcome (hal::FrameStatus):
    std::uint64_t frames_ok = 0;
    std::uint64_t frames_timeout = 0;
    std::uint64_t frames_dropped = 0;      ///< grabs that reported lost frames (status dropped)
    std::uint64_t frames_corrupt = 0;
    std::uint64_t frames_end_of_stream = 0;
    std::uint64_t frames_device_fault = 0;
    std::uint64_t frames_lost = 0;         ///< frames the device lost (sum of FrameMeta::frames_dropped)
    std::uint64_t frames_unused = 0;       ///< good frames grabbed while a full pass ran on an earlier one
    // Detection:
    std::uint64_t full_passes = 0;         ///< full-frame passes begun (both images)
    std::uint64_t along_passes = 0;        ///< tracking passes (both images, on the tiles)
    // The tracker's outcomes (one per frame it stepped on):
    std::uint64_t init = 0;                ///< first model, or after a frame without one
    std::uint64_t tracked = 0;
    std::uint64_t reinit = 0;              ///< lost on the tiles; the full frame's fresh tracing replaced the model
    std::uint64_t lost = 0;                ///< no model from the frame
    std::uint64_t models_delivered = 0;    ///< perception_delivered calls
    hal::Timestamp last_delivery{};        ///< when the last model was delivered
    std::uint64_t last_frame_number = 0;   ///< of the frame the last model came from
    hal::Timestamp last_capture{};         ///< its capture time
};

class PerceptionTask final : public rt::Task {
public:
    /// Start-up: checks that the camera delivers rgb8 images of the
    /// detector's size (and that an incremental full pass has a
    /// NetworkDetector), allocates both frame buffer pairs, the detector's
    /// output maps, the predicted polylines and the model. Everything passed
    /// in must outlive the task; the tracker must have been created for the
    /// same image size and rectified pair as the camera's.
    static Result<std::unique_ptr<PerceptionTask>> create(hal::Clock& clock, hal::StereoCamera& camera,
                                                          detect::ThreadDetector& detector, track::ThreadTracker& tracker,
                                                          rt::SafetySupervisor& supervisor,
                                                          const PerceptionTaskConfig& config);

    Status run(const rt::CycleContext& cycle) noexcept override;

    const PerceptionCounters& counters() const noexcept { return counters_; }
    /// The last model delivered (valid when has_model()).
    bool has_model() const noexcept { return has_model_; }
    const recon::ThreadModel& model() const noexcept { return *model_; }
    /// The tracker's report of the last frame it stepped on.
    const track::TrackingReport& last_report() const noexcept { return report_; }
    /// True while a full pass spread over activations is in progress.
    bool full_pass_pending() const noexcept { return pass_ != Pass::none; }

    PerceptionTask(const PerceptionTask&) = delete;
    PerceptionTask& operator=(const PerceptionTask&) = delete;
    ~PerceptionTask() override;

private:
    enum class Pass : std::uint8_t { none, left, right };
    struct FramePair {
        ImageBuffer left;
        ImageBuffer right;
        hal::FrameMeta meta;
    };
    PerceptionTask(hal::Clock& clock, hal::StereoCamera& camera, detect::ThreadDetector& detector,
                   detect::NetworkDetector* incremental, track::ThreadTracker& tracker, rt::SafetySupervisor& supervisor,
                   const PerceptionTaskConfig& config, int width, int height);
    void count_grab(const hal::FrameMeta& meta) noexcept;
    Status track_along() noexcept;
    Status start_full_pass() noexcept;
    Status continue_full_pass() noexcept;
    /// The tracker's step on the full pass's maps.
    void finish_full_pass() noexcept;
    /// A model from frame `f`: reported to the supervisor.
    void deliver(const FramePair& f) noexcept;
    detect::DetectionView out(int camera) noexcept;

    hal::Clock& clock_;
    hal::StereoCamera& camera_;
    detect::ThreadDetector& detector_;
    detect::NetworkDetector* incremental_ = nullptr; ///< the detector, when it can spread a full pass
    track::ThreadTracker& tracker_;
    rt::SafetySupervisor& supervisor_;
    PerceptionTaskConfig config_;

    std::array<FramePair, 2> frames_;
    int held_ = 0;                 ///< frames_[held_]: the frame perception works on; the other one is grabbed into
    std::array<ImageBuffer, 2> probability_;
    std::array<ImageBuffer, 2> observed_;
    std::vector<float> predicted_left_, predicted_right_;
    std::unique_ptr<recon::ThreadModel> model_;
    track::TrackingReport report_{};
    bool has_model_ = false;
    bool required_ = false;

    Pass pass_ = Pass::none;
    bool pass_after_loss_ = false; ///< the pending full pass follows a loss on the tiles
    /// Why the tiles lost the model, kept for the reinit report that the full
    /// pass makes (it would otherwise say only "reinit").
    std::array<char, 128> loss_reason_{};
    int pass_batches_left_ = 0;    ///< of the current image's pass
    PerceptionCounters counters_{};
};

} // namespace sb::perception
