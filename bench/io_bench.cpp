#include "io_bench.hpp"

#include <filesystem>

#include <opencv2/core.hpp>

#include "suturebox/geometry/reference_rigs.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"
#include "suturebox/io/sequence.hpp"
#include "suturebox/io/stereo_rectifier.hpp"

namespace sb::bench {
namespace {

void fill(ImageBuffer& b, std::uint64_t seed) {
    cv::Mat m(b.height(), b.width(), b.channels() == 3 ? CV_8UC3 : CV_8UC1, b.data(), b.stride());
    cv::RNG rng(seed);
    rng.fill(m, cv::RNG::UNIFORM, 0, 256);
}

CaseResult failed(const std::string& name, const std::string& why) {
    CaseResult r;
    r.name = name;
    r.note = "setup failed: " + why;
    return r;
}

} // namespace

std::vector<CaseResult> run_io_benchmarks(const std::string& scratch_dir) {
    std::vector<CaseResult> results;
    StereoCalibrationFile calib;
    calib.calibration = geo::zed_mini_like_rig();
    const int width = calib.calibration.width, height = calib.calibration.height;
    auto rect = geo::stereo_rectify_zero_disparity(calib.calibration);
    if (!rect) return {failed("rectify_1280x720_rgb", rect.error().reason)};
    calib.rectification = *rect;

    // ---- rectify one raw 1280x720 RGB image ----
    auto rectifier = StereoRectifier::create(calib.calibration, calib.rectification);
    if (!rectifier) return {failed("rectify_1280x720_rgb", rectifier.error().reason)};
    ImageBuffer raw(width, height, PixelFormat::rgb8), out(width, height, PixelFormat::rgb8);
    fill(raw, 1);
    const cv::Mat raw_mat(height, width, CV_8UC3, raw.data(), raw.stride());
    cv::Mat out_mat(height, width, CV_8UC3, out.data(), out.stride());
    results.push_back(time_case("rectify_1280x720_rgb", "bilinear remap through precomputed fixed-point maps", 3, 50,
                                [&] { (void)rectifier->rectify(0, raw_mat, out_mat); }));

    // ---- read one recorded frame (left, right, 2 detections, 2 masks) ----
    const auto read_case_failed = [&](const std::string& why) {
        results.push_back(failed("sequence_read_frame_1280x720", why));
        return results;
    };
    const std::string seq = scratch_dir + "/bench_sequence";
    // An earlier run's sequence is replaced by the writer (it is ours).
    auto writer = SequenceWriter::create(seq, calib, /*rectified=*/true, LengthUnit::mm);
    if (!writer) return read_case_failed(writer.error().message());
    ImageBuffer l(width, height, PixelFormat::rgb8), r(width, height, PixelFormat::rgb8);
    ImageBuffer dl(width, height, PixelFormat::gray8), dr(width, height, PixelFormat::gray8);
    ImageBuffer gl(width, height, PixelFormat::gray8), gr(width, height, PixelFormat::gray8);
    for (auto* b : {&l, &r, &dl, &dr, &gl, &gr}) fill(*b, 2);
    for (int f = 0; f < 2; ++f) {
        SequenceFrame meta;
        meta.index = f;
        meta.t_ns = 1'000'000'000LL * (f + 1);
        SequenceWriter::FrameImages images{l.view(), r.view(), dl.view(), dr.view(), gl.view(), gr.view(), {}, {}, {}, {}};
        if (auto s = writer->append(meta, images); !s)
            return read_case_failed(s.error().message());
    }
    if (auto s = writer->finish(); !s)
        return read_case_failed(s.error().message());
    auto reader = SequenceReader::open(seq);
    if (!reader) return read_case_failed(reader.error().message());
    auto buffers = reader->make_buffers();
    std::size_t frame = 0;
    results.push_back(time_case("sequence_read_frame_1280x720", "P6 left+right, P5 det and gt masks, from the page cache",
                                3, 50, [&] {
                                    (void)reader->read_frame(frame, buffers);
                                    frame ^= 1;
                                }));
    std::error_code ec;
    std::filesystem::remove_all(seq, ec); // the recording this benchmark just wrote
    return results;
}

} // namespace sb::bench
