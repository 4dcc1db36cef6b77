#include "suturebox/camera/v4l2_source.hpp"

#include <fcntl.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/select.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>

namespace sb::camera {

namespace {

int xioctl(int fd, unsigned long request, void* arg) noexcept {
    int r;
    do {
        r = ::ioctl(fd, request, arg);
    } while (r == -1 && errno == EINTR);
    return r;
}

std::int64_t monotonic_now_ns() noexcept {
    timespec ts{};
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

} // namespace

V4l2FrameSource::V4l2FrameSource(std::string device, int width, int height, int fps, int buffers)
    : device_(std::move(device)), width_(width), height_(height), fps_(fps),
      buffer_count_(buffers < 2 ? 2 : (buffers > kMaxBuffers ? kMaxBuffers : buffers)) {}

V4l2FrameSource::~V4l2FrameSource() { stop(); }

Status V4l2FrameSource::failed(const char* call, const char* reason) {
    error_ = device_ + ": " + call + ": " + std::strerror(errno);
    stop();
    return fail(Errc::device_fault, reason);
}

Status V4l2FrameSource::start() {
    error_.clear();
    if (fd_ >= 0) return fail(Errc::not_ready, "the camera is already started");
    fd_ = ::open(device_.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
    if (fd_ < 0) {
        error_ = device_ + ": cannot open: " + std::strerror(errno);
        return fail(Errc::io_error, "the camera device cannot be opened");
    }
    v4l2_capability cap{};
    if (xioctl(fd_, VIDIOC_QUERYCAP, &cap) != 0) return failed("VIDIOC_QUERYCAP", "not a V4L2 device");
    if (!(cap.capabilities & V4L2_CAP_VIDEO_CAPTURE) || !(cap.capabilities & V4L2_CAP_STREAMING)) {
        errno = ENOTSUP;
        return failed("capabilities", "the device cannot stream video capture");
    }
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    fmt.fmt.pix.width = static_cast<__u32>(width_);
    fmt.fmt.pix.height = static_cast<__u32>(height_);
    fmt.fmt.pix.pixelformat = V4L2_PIX_FMT_YUYV;
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    if (xioctl(fd_, VIDIOC_S_FMT, &fmt) != 0) return failed("VIDIOC_S_FMT", "the device refused the format");
    if (fmt.fmt.pix.width != static_cast<__u32>(width_) || fmt.fmt.pix.height != static_cast<__u32>(height_) ||
        fmt.fmt.pix.pixelformat != V4L2_PIX_FMT_YUYV) {
        errno = EINVAL;
        error_ = device_ + ": the device offers " + std::to_string(fmt.fmt.pix.width) + "x" + std::to_string(fmt.fmt.pix.height) +
                 " instead of " + std::to_string(width_) + "x" + std::to_string(height_) + " YUYV";
        stop();
        return fail(Errc::device_fault, "the device does not offer the format");
    }
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    parm.parm.capture.timeperframe.numerator = 1;
    parm.parm.capture.timeperframe.denominator = static_cast<__u32>(fps_);
    if (xioctl(fd_, VIDIOC_S_PARM, &parm) != 0) return failed("VIDIOC_S_PARM", "the device refused the frame rate");
    v4l2_requestbuffers req{};
    req.count = static_cast<__u32>(buffer_count_);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (xioctl(fd_, VIDIOC_REQBUFS, &req) != 0 || req.count < 2) return failed("VIDIOC_REQBUFS", "the device gave no buffers");
    for (unsigned i = 0; i < req.count && i < static_cast<unsigned>(kMaxBuffers); ++i) {
        v4l2_buffer buf{};
        buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        buf.memory = V4L2_MEMORY_MMAP;
        buf.index = i;
        if (xioctl(fd_, VIDIOC_QUERYBUF, &buf) != 0) return failed("VIDIOC_QUERYBUF", "a buffer cannot be queried");
        void* p = ::mmap(nullptr, buf.length, PROT_READ | PROT_WRITE, MAP_SHARED, fd_, buf.m.offset);
        if (p == MAP_FAILED) return failed("mmap", "a buffer cannot be mapped");
        buffers_[i] = {p, buf.length};
        mapped_ = static_cast<int>(i) + 1;
        if (xioctl(fd_, VIDIOC_QBUF, &buf) != 0) return failed("VIDIOC_QBUF", "a buffer cannot be queued");
    }
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (xioctl(fd_, VIDIOC_STREAMON, &type) != 0) return failed("VIDIOC_STREAMON", "the device does not stream");
    skipped_ = 0;
    streaming_ = true;
    return {};
}

void V4l2FrameSource::stop() noexcept {
    if (fd_ < 0) return;
    if (streaming_) {
        v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        xioctl(fd_, VIDIOC_STREAMOFF, &type);
        streaming_ = false;
    }
    for (int i = 0; i < mapped_; ++i) ::munmap(buffers_[static_cast<std::size_t>(i)].start, buffers_[static_cast<std::size_t>(i)].length);
    mapped_ = 0;
    dequeued_ = -1;
    ::close(fd_);
    fd_ = -1;
}

SourceStatus V4l2FrameSource::next(hal::Timestamp deadline, RawFrame& out) noexcept {
    if (fd_ < 0 || !streaming_) return SourceStatus::device_fault;
    if (dequeued_ >= 0) release(); // the caller forgot: never hold two buffers
    for (;;) {
        const std::int64_t left = deadline.ns - monotonic_now_ns();
        if (left <= 0) return SourceStatus::timeout;
        fd_set set;
        FD_ZERO(&set);
        FD_SET(fd_, &set);
        timeval tv{static_cast<time_t>(left / 1'000'000'000), static_cast<suseconds_t>((left % 1'000'000'000) / 1000)};
        const int r = ::select(fd_ + 1, &set, nullptr, nullptr, &tv);
        if (r < 0 && errno == EINTR) continue;
        if (r < 0) return SourceStatus::device_fault;
        if (r == 0) return SourceStatus::timeout;
        v4l2_buffer buf{};
        buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
        buf.memory = V4L2_MEMORY_MMAP;
        if (xioctl(fd_, VIDIOC_DQBUF, &buf) != 0) {
            if (errno == EAGAIN) continue;
            return SourceStatus::device_fault;
        }
        if (buf.index >= static_cast<__u32>(mapped_)) return SourceStatus::device_fault;
        // Drain to the newest frame: every older one goes back to the
        // device at once. Bounded: at most the buffers there are.
        for (int drained = 0; drained < mapped_; ++drained) {
            v4l2_buffer newer{};
            newer.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
            newer.memory = V4L2_MEMORY_MMAP;
            if (xioctl(fd_, VIDIOC_DQBUF, &newer) != 0) break; // EAGAIN: none newer (an error shows at the next call)
            if (newer.index >= static_cast<__u32>(mapped_)) return SourceStatus::device_fault;
            xioctl(fd_, VIDIOC_QBUF, &buf);
            ++skipped_;
            buf = newer;
        }
        dequeued_ = static_cast<int>(buf.index);
        out.data = static_cast<const std::uint8_t*>(buffers_[buf.index].start);
        out.bytes = (buf.flags & V4L2_BUF_FLAG_ERROR) ? 0 : buf.bytesused; // a frame the device flags is corrupt
        out.sequence = buf.sequence;
        out.capture_time = hal::Timestamp{static_cast<std::int64_t>(buf.timestamp.tv_sec) * 1'000'000'000 +
                                          static_cast<std::int64_t>(buf.timestamp.tv_usec) * 1000};
        return SourceStatus::frame;
    }
}

void V4l2FrameSource::release() noexcept {
    if (fd_ < 0 || dequeued_ < 0) return;
    v4l2_buffer buf{};
    buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    buf.memory = V4L2_MEMORY_MMAP;
    buf.index = static_cast<__u32>(dequeued_);
    xioctl(fd_, VIDIOC_QBUF, &buf);
    dequeued_ = -1;
}

} // namespace sb::camera
