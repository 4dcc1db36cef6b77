#include "suturebox/camera/replay_camera.hpp"

#include <cstring>

namespace sb::camera {

ReplayStereoCamera::ReplayStereoCamera(SequenceReader reader, hal::Clock& clock, bool real_time)
    : reader_(std::move(reader)), clock_(clock), real_time_(real_time) {
    info_.width = reader_.width();
    info_.height = reader_.height();
    info_.format = reader_.image_format();
    if (reader_.frame_count() >= 2)
        info_.nominal_period_ns = (reader_.frame(reader_.frame_count() - 1).t_ns - reader_.frame(0).t_ns) /
                                  static_cast<std::int64_t>(reader_.frame_count() - 1);
    buffers_ = reader_.make_buffers();
}

Result<std::unique_ptr<ReplayStereoCamera>> ReplayStereoCamera::open(const std::string& sequence_dir, hal::Clock& clock,
                                                                     bool real_time, std::string& why) {
    auto reader = SequenceReader::open(sequence_dir);
    if (!reader) {
        why = reader.error().message();
        return fail(Errc::io_error, "the recorded sequence cannot be opened");
    }
    return std::unique_ptr<ReplayStereoCamera>(new ReplayStereoCamera(std::move(*reader), clock, real_time));
}

Status ReplayStereoCamera::start() {
    next_ = 0;
    start_ = clock_.now();
    first_t_ns_ = reader_.frame_count() > 0 ? reader_.frame(0).t_ns : 0;
    return {};
}

hal::FrameMeta ReplayStereoCamera::grab(ImageView left, ImageView right, hal::Timestamp deadline) noexcept {
    hal::FrameMeta meta;
    for (const ImageView* v : {&left, &right})
        if (v->empty() || v->width != info_.width || v->height != info_.height || v->format != info_.format) {
            meta.status = hal::FrameStatus::corrupt;
            return meta;
        }
    if (next_ >= reader_.frame_count()) {
        meta.status = hal::FrameStatus::end_of_stream;
        return meta;
    }
    const SequenceFrame& f = reader_.frame(next_);
    const hal::Timestamp due = real_time_ ? start_ + (f.t_ns - first_t_ns_) : hal::Timestamp{f.t_ns};
    if (real_time_) {
        if (due > deadline) {
            (void)clock_.sleep_until(deadline);
            meta.status = hal::FrameStatus::timeout;
            return meta;
        }
        (void)clock_.sleep_until(due);
    }
    meta.capture_time = due;
    meta.frame_number = static_cast<std::uint64_t>(f.index);
    if (next_ > 0 && f.index > last_index_ + 1) meta.frames_dropped = static_cast<std::uint32_t>(f.index - last_index_ - 1);
    last_index_ = f.index;
    const std::size_t i = next_++;
    auto read = reader_.read_frame(i, buffers_);
    if (!read) {
        ++corrupt_frames_;
        last_corrupt_ = i;
        meta.status = hal::FrameStatus::corrupt;
        return meta;
    }
    for (int y = 0; y < info_.height; ++y) {
        const std::size_t n = static_cast<std::size_t>(info_.width) * static_cast<std::size_t>(channels_of(info_.format));
        std::memcpy(left.row(y), buffers_.left.data() + static_cast<std::size_t>(y) * buffers_.left.stride(), n);
        std::memcpy(right.row(y), buffers_.right.data() + static_cast<std::size_t>(y) * buffers_.right.stride(), n);
    }
    meta.status = hal::FrameStatus::ok; // a gap in the recorded indices is information (frames_dropped)
    return meta;
}

std::string ReplayStereoCamera::describe_corrupt_frame() {
    if (corrupt_frames_ == 0) return "";
    auto read = reader_.read_frame(last_corrupt_, buffers_);
    return read ? "" : read.error().message();
}

} // namespace sb::camera
