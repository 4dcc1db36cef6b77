#include "sequence_recording.hpp"

namespace sb::app {

std::unique_ptr<SequenceRecording> SequenceRecording::create(const std::string& dir,
                                                             const StereoCalibrationFile& calibration,
                                                             const std::optional<Eigen::Matrix4d>& T_world_camera,
                                                             camera::RecordingStereoCamera& ring, std::string& why) {
    auto writer = SequenceWriter::create(dir, calibration, /*rectified=*/true, calibration.calibration.units, T_world_camera);
    if (!writer) {
        why = writer.error().message();
        return nullptr;
    }
    return std::unique_ptr<SequenceRecording>(new SequenceRecording(std::move(*writer), ring, dir));
}

bool SequenceRecording::drain(std::string& why) {
    camera::RecordingStereoCamera::Frame f;
    while (ring_.take(f)) {
        SequenceFrame meta;
        meta.index = static_cast<int>(f.frame_number);
        meta.t_ns = f.capture_time.ns;
        SequenceWriter::FrameImages images;
        images.left = f.left;
        images.right = f.right;
        auto w = writer_.append(meta, images);
        ring_.release();
        if (!w) {
            why = w.error().message();
            return false;
        }
        ++written_;
    }
    return true;
}

bool SequenceRecording::finish(std::string& why) {
    if (written_ == 0) {
        why = dir_ + ": no frame was grabbed, so there is no sequence to write";
        return false;
    }
    if (auto f = writer_.finish(); !f) {
        why = f.error().message();
        return false;
    }
    return true;
}

} // namespace sb::app
