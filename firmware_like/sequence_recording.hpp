#pragma once
// `suturebox run --record DIR`: the frames the perception task grabbed,
// written as a recorded sequence (docs/recording-format.md) through the one
// SequenceWriter, between cycles: the cycle only copies them into the
// recording camera's ring (src/camera recording_camera.hpp).
#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include <Eigen/Core>

#include "control_box.hpp"
#include "suturebox/camera/recording_camera.hpp"
#include "suturebox/io/sequence.hpp"

namespace sb::app {

class SequenceRecording final : public SessionRecording {
public:
    /// Starts DIR as an output folder (an existing DIR is replaced only if
    /// suturebox wrote all of it) with the calibration; before the run, so
    /// a refused DIR costs no trial. Errors in `why`.
    static std::unique_ptr<SequenceRecording> create(const std::string& dir, const StereoCalibrationFile& calibration,
                                                     const std::optional<Eigen::Matrix4d>& T_world_camera,
                                                     camera::RecordingStereoCamera& ring, std::string& why);

    bool drain(std::string& why) override;
    /// Writes sequence.yml and moves DIR into place. Without a frame there is
    /// no sequence (the format needs one): an error, and nothing is left.
    bool finish(std::string& why);

    std::uint64_t written() const noexcept { return written_; }
    std::uint64_t dropped() const noexcept { return ring_.dropped(); }
    const std::string& dir() const noexcept { return dir_; }

private:
    SequenceRecording(SequenceWriter writer, camera::RecordingStereoCamera& ring, std::string dir)
        : writer_(std::move(writer)), ring_(ring), dir_(std::move(dir)) {}
    SequenceWriter writer_;
    camera::RecordingStereoCamera& ring_;
    std::string dir_;
    std::uint64_t written_ = 0;
};

} // namespace sb::app
