// `suturebox check-seq SEQ`: validates a recorded sequence the way the replay
// driver will consume it: opens it (every key, the calibration, every image
// header), then reads every frame into the buffers allocated once, and
// reports what the sequence holds. For a lab converting its own data.
#include <cstdio>

#include "cli_args.hpp"
#include "commands.hpp"
#include "suturebox/io/sequence.hpp"

namespace sb::app {

int run_check_seq(const Args& in) {
    Args args = in;
    const bool help = take_flag(args, "--help");
    if (help || args.size() != 1) {
        std::fprintf(help ? stdout : stderr,
                     "usage: suturebox check-seq SEQ_DIR\n"
                     "  Validates a recorded sequence (docs/recording-format.md) and reads every frame.\n");
        return help ? kExitOk : kExitBadInput;
    }
    auto reader = SequenceReader::open(args[0]);
    if (!reader) {
        std::fprintf(stderr, "suturebox check-seq: %s\n", reader.error().message().c_str());
        return kExitBadInput;
    }
    auto buffers = reader->make_buffers();
    std::size_t with_det = 0, with_gt_mask = 0, with_gt_curve = 0, with_tail = 0;
    for (std::size_t i = 0; i < reader->frame_count(); ++i) {
        auto ok = reader->read_frame(i, buffers);
        if (!ok) {
            std::fprintf(stderr, "suturebox check-seq: %s\n", ok.error().message().c_str());
            return kExitBadInput;
        }
        const SequenceFrame& f = reader->frame(i);
        with_det += buffers.has_det_left && buffers.has_det_right;
        with_gt_mask += buffers.has_gt_mask_left && buffers.has_gt_mask_right;
        with_gt_curve += f.gt_curve.rows() > 0;
        with_tail += f.gt_tail_length.has_value();
    }
    const auto& d = reader->description();
    const auto& frames = d.frames;
    const double seconds = frames.size() > 1 ? 1e-9 * static_cast<double>(frames.back().t_ns - frames.front().t_ns) : 0.0;
    std::printf("sequence: %s\n", reader->sequence_file().c_str());
    std::printf("frames: %zu over %.3f s\n", frames.size(), seconds);
    std::printf("images: %d x %d %s, %s\n", reader->width(), reader->height(),
                reader->image_format() == PixelFormat::rgb8 ? "RGB (P6)" : "gray (P5)",
                d.rectified ? "rectified" : "raw (rectified on read)");
    std::printf("units: %s\n", std::string(to_string(d.units)).c_str());
    std::printf("recorded detections: %zu frames; ground-truth masks: %zu; ground-truth curves: %zu; tail lengths: %zu\n",
                with_det, with_gt_mask, with_gt_curve, with_tail);
    std::printf("ok\n");
    return kExitOk;
}

} // namespace sb::app
