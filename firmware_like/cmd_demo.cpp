// `suturebox demo`: the most complete end-to-end path that exists until the
// simulated rig and the control loop do (issues 3-7). It
//   1. takes the reference ZED-Mini-like rig (geo::zed_mini_like_rig:
//      distortion, a slightly rotated right camera) and computes its
//      rectification;
//   2. generates a seeded moving 3D thread and records it as a sequence in
//      the interchange format (rectified images with the thread drawn
//      anti-aliased, detection maps, ground-truth masks and centre lines);
//   3. reads the sequence back through the validating reader, and for each
//      frame projects the recorded centre line into both rectified images
//      with pixel noise (standing in for the 2D tracer of issue 5), and runs
//      module 3: 2D NURBS fits, matching by spline parameter, triangulation,
//      3D NURBS fit and the rejection checks;
//   4. writes result.yml and compares every model with the ground truth.
// The same seed gives the same files bit for bit.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <random>
#include <vector>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "cli_args.hpp"
#include "commands.hpp"
#include "rig_config.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/geometry/reference_rigs.hpp"
#include "suturebox/geometry/rotation.hpp"
#include "suturebox/geometry/stereo_rectify.hpp"
#include "suturebox/io/result_file.hpp"
#include "suturebox/io/result_from_curve.hpp"
#include "suturebox/io/sequence.hpp"
#include "suturebox/reconstruction/thread_reconstructor.hpp"

namespace sb::app {

namespace {

constexpr int kGtPoints = 200;   // ground-truth centre-line samples per frame
constexpr int kTracePoints = 400; // dense 2D trace points per image

/// The shape of the demo thread; one draw per run from the seed.
struct ThreadShape {
    double length = 150.0;
    double amplitude = 20.0;
    double frequency = 3.0;
    double phase = 0.0;
    double depth_wave = 10.0;
};

/// Centre line at frame f, s in [0, 1] from head to tail, left rectified
/// camera frame (mm): a wavy thread 25-30 cm from the camera, drifting and
/// turning slowly from frame to frame.
Eigen::Vector3d thread_point(const ThreadShape& sh, int frame, double s) {
    const double turn = 0.04 * frame;
    const double phase = sh.phase + 0.15 * frame;
    const Eigen::Vector3d local(sh.length * 0.85 * (s - 0.5), sh.amplitude * std::sin(sh.frequency * s * M_PI + phase),
                                sh.depth_wave * std::sin(2.0 * M_PI * s + 0.5 * phase));
    const Eigen::Matrix3d Rz = geo::rotation_matrix(Eigen::Vector3d(0.0, 0.0, turn));
    return Rz * local + Eigen::Vector3d(3.0 * frame, 5.0, 280.0);
}

cv::Mat wrap(ImageBuffer& b) {
    return cv::Mat(b.height(), b.width(), b.channels() == 3 ? CV_8UC3 : CV_8UC1, b.data(), b.stride());
}

/// Draws the projected centre line (sub-pixel, anti-aliased).
void draw_thread(cv::Mat& img, const std::vector<Eigen::Vector2d>& px, const cv::Scalar& colour, int thickness) {
    constexpr int kShift = 4; // 1/16 px vertex precision
    std::vector<cv::Point> pts;
    pts.reserve(px.size());
    for (const auto& p : px)
        pts.emplace_back(static_cast<int>(std::lround(p.x() * (1 << kShift))),
                         static_cast<int>(std::lround(p.y() * (1 << kShift))));
    cv::polylines(img, pts, false, colour, thickness, cv::LINE_AA, kShift);
}

/// Distance from p to the polyline `line` (rows are points).
double distance_to_polyline(const Eigen::Vector3d& p, const Eigen::MatrixX3d& line) {
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index k = 0; k + 1 < line.rows(); ++k) {
        const Eigen::Vector3d a = line.row(k).transpose();
        const Eigen::Vector3d ab = line.row(k + 1).transpose() - a;
        const double t = std::clamp((p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-300), 0.0, 1.0);
        best = std::min(best, (a + t * ab - p).norm());
    }
    return best;
}

int usage() {
    std::fprintf(stderr,
                 "usage: suturebox demo [--out DIR] [--seed N] [--frames N] [--config RIG.yml] [--max-error-mm E]\n");
    return kExitBadInput;
}

} // namespace

int run_demo(const Args& in) {
    Args args = in;
    if (take_flag(args, "--help")) {
        std::printf("usage: suturebox demo [--out DIR] [--seed N] [--frames N] [--config RIG.yml] [--max-error-mm E]\n"
                    "  Synthetic end-to-end run of the path that exists today (see docs/architecture.md):\n"
                    "  records a seeded synthetic stereo sequence in DIR/sequence, reconstructs the\n"
                    "  thread of every frame (module 3) and writes DIR/result.yml. Exit 1 when a frame\n"
                    "  is rejected or the mean 3D error exceeds E mm (default 1.0).\n"
                    "  Defaults: DIR out/demo, N seed 1, 10 frames, %s.\n",
                    kDefaultRigConfig);
        return kExitOk;
    }
    bool bad = false;
    const std::string out = take_option(args, "--out", bad).value_or("out/demo");
    const auto seed = parse_integer(take_option(args, "--seed", bad).value_or("1"));
    const auto frames = parse_integer(take_option(args, "--frames", bad).value_or("10"));
    const std::string config_path = take_option(args, "--config", bad).value_or(kDefaultRigConfig);
    const std::string max_error_text = take_option(args, "--max-error-mm", bad).value_or("1.0");
    if (bad || !args.empty() || !seed || *seed < 0 || !frames || *frames < 1 || *frames > 10000) return usage();
    const double max_error_mm = std::atof(max_error_text.c_str());
    if (!(max_error_mm > 0.0)) return usage();

    // ---- boot: configuration and calibration ----
    auto config = load_rig_config(config_path);
    if (!config) {
        std::fprintf(stderr, "suturebox demo: %s\n", config.error().message().c_str());
        return kExitBadInput;
    }
    StereoCalibrationFile calib;
    calib.calibration = geo::zed_mini_like_rig();
    auto rect = geo::stereo_rectify_zero_disparity(calib.calibration);
    if (!rect) {
        std::fprintf(stderr, "suturebox demo: rectification of the demo rig failed: %s\n", rect.error().reason);
        return kExitInternal;
    }
    calib.rectification = *rect;
    auto stereo = RectifiedStereo::from_projections(rect->P1, rect->P2);
    if (!stereo) {
        std::fprintf(stderr, "suturebox demo: %s\n", stereo.error().reason);
        return kExitInternal;
    }

    // ---- record the synthetic sequence ----
    const std::string seq_dir = out + "/sequence";
    // Replaced only if it is an earlier demo's (file_access.hpp: OutputFolder).
    Eigen::Matrix4d T_world_camera;
    // Camera 35 cm above the table looking straight down: camera x = world x,
    // camera y = -world y, camera z (optical axis) = -world z.
    T_world_camera << 1, 0, 0, 0, 0, -1, 0, 0, 0, 0, -1, 350, 0, 0, 0, 1;
    auto writer = SequenceWriter::create(seq_dir, calib, /*rectified=*/true, LengthUnit::mm, T_world_camera);
    if (!writer) {
        std::fprintf(stderr, "suturebox demo: %s\n", writer.error().message().c_str());
        return kExitBadInput;
    }
    std::mt19937_64 rng(static_cast<std::uint64_t>(*seed));
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    ThreadShape shape;
    shape.length = 120.0 + 60.0 * uni(rng);
    shape.amplitude = 10.0 + 20.0 * uni(rng);
    shape.frequency = 1.5 + 1.5 * uni(rng);
    shape.phase = 2.0 * M_PI * uni(rng);
    shape.depth_wave = 5.0 + 15.0 * uni(rng);

    const int w = calib.calibration.width, h = calib.calibration.height;
    ImageBuffer left(w, h, PixelFormat::rgb8), right(w, h, PixelFormat::rgb8);
    ImageBuffer det_l(w, h, PixelFormat::gray8), det_r(w, h, PixelFormat::gray8);
    ImageBuffer gt_l(w, h, PixelFormat::gray8), gt_r(w, h, PixelFormat::gray8);
    cv::RNG cv_rng(static_cast<std::uint64_t>(*seed) + 1);
    for (int f = 0; f < *frames; ++f) {
        SequenceFrame meta;
        meta.index = f;
        meta.t_ns = 1'000'000'000LL + static_cast<std::int64_t>(f) * 400'000'000LL; // 2.5 fps, as in the paper
        meta.tier = 1;
        meta.gt_curve.resize(kGtPoints, 3);
        std::vector<Eigen::Vector2d> px_l, px_r;
        for (int k = 0; k < kTracePoints; ++k) {
            const Eigen::Vector3d p = thread_point(shape, f, static_cast<double>(k) / (kTracePoints - 1));
            auto px = stereo->project(p);
            if (!px) {
                std::fprintf(stderr, "suturebox demo: thread behind the camera (internal error)\n");
                return kExitInternal;
            }
            px_l.push_back(px->left);
            px_r.push_back(px->right);
        }
        for (int k = 0; k < kGtPoints; ++k)
            meta.gt_curve.row(k) = thread_point(shape, f, static_cast<double>(k) / (kGtPoints - 1)).transpose();
        for (auto* pair : {&left, &right}) {
            cv::Mat img = wrap(*pair);
            img.setTo(cv::Scalar(150, 38, 40)); // red background, RGB
            cv::Mat noise(img.size(), CV_8UC3);
            cv_rng.fill(noise, cv::RNG::NORMAL, cv::Scalar::all(0), cv::Scalar::all(6));
            img += noise;
        }
        cv::Mat l = wrap(left), r = wrap(right), dl = wrap(det_l), dr = wrap(det_r), gl = wrap(gt_l), gr = wrap(gt_r);
        draw_thread(l, px_l, cv::Scalar(226, 212, 182), 2);
        draw_thread(r, px_r, cv::Scalar(226, 212, 182), 2);
        dl.setTo(0);
        dr.setTo(0);
        draw_thread(dl, px_l, cv::Scalar(255), 2);
        draw_thread(dr, px_r, cv::Scalar(255), 2);
        cv::threshold(dl, gl, 127, 255, cv::THRESH_BINARY);
        cv::threshold(dr, gr, 127, 255, cv::THRESH_BINARY);
        SequenceWriter::FrameImages images;
        images.left = left.view();
        images.right = right.view();
        images.det_left = det_l.view();
        images.det_right = det_r.view();
        images.gt_mask_left = gt_l.view();
        images.gt_mask_right = gt_r.view();
        if (auto s = writer->append(meta, images); !s) {
            std::fprintf(stderr, "suturebox demo: %s\n", s.error().message().c_str());
            return kExitBadInput;
        }
    }
    if (auto s = writer->finish(); !s) {
        std::fprintf(stderr, "suturebox demo: %s\n", s.error().message().c_str());
        return kExitBadInput;
    }

    // ---- replay it through the validating reader and reconstruct ----
    auto reader = SequenceReader::open(seq_dir);
    if (!reader) {
        std::fprintf(stderr, "suturebox demo: %s\n", reader.error().message().c_str());
        return kExitFailed;
    }
    auto replay_stereo =
        RectifiedStereo::from_projections(reader->calibration().rectification.P1, reader->calibration().rectification.P2);
    if (!replay_stereo) {
        std::fprintf(stderr, "suturebox demo: %s: %s\n", reader->sequence_file().c_str(), replay_stereo.error().reason);
        return kExitFailed;
    }
    const recon::ReconstructionParams params = reconstruction_params(*config);
    auto reconstructor = recon::ThreadReconstructor::create(*replay_stereo, params);
    if (!reconstructor) {
        std::fprintf(stderr, "suturebox demo: %s: %s\n", config_path.c_str(), reconstructor.error().reason);
        return kExitBadInput;
    }
    auto buffers = reader->make_buffers();
    auto model = std::make_unique<recon::ThreadModel>();
    std::mt19937_64 trace_rng(static_cast<std::uint64_t>(*seed) + 2);
    std::normal_distribution<double> pixel_noise(0.0, 0.3);

    const std::string result_path = out + "/result.yml";
    ResultFile result;
    result.units = reader->description().units;
    int accepted = 0;
    double error_sum = 0.0, error_max = 0.0, reproj_sum = 0.0;
    std::printf("frame  accepted  matches  reproj_mean_px  reproj_max_px  err3d_mean_mm  err3d_max_mm\n");
    for (std::size_t i = 0; i < reader->frame_count(); ++i) {
        if (auto s = reader->read_frame(i, buffers); !s) {
            std::fprintf(stderr, "suturebox demo: %s\n", s.error().message().c_str());
            return kExitFailed;
        }
        const SequenceFrame& fr = reader->frame(i);
        // Stand-in for the 2D tracer (issue 5): the recorded centre line,
        // densified, projected, with 0.3 px of tracing noise.
        std::vector<Eigen::Vector2d> trace_l, trace_r;
        for (Eigen::Index k = 0; k + 1 < fr.gt_curve.rows(); ++k) {
            for (int q = 0; q < 2; ++q) {
                const Eigen::Vector3d p = fr.gt_curve.row(k).transpose() +
                                          0.5 * q * (fr.gt_curve.row(k + 1) - fr.gt_curve.row(k)).transpose();
                auto px = replay_stereo->project(p);
                if (!px) continue;
                trace_l.push_back(px->left + Eigen::Vector2d(pixel_noise(trace_rng), pixel_noise(trace_rng)));
                trace_r.push_back(px->right + Eigen::Vector2d(pixel_noise(trace_rng), pixel_noise(trace_rng)));
            }
        }
        auto report = (*reconstructor)->reconstruct(trace_l, trace_r, *model);
        ResultFrame rf;
        rf.index = fr.index;
        if (!report || !report->accepted) {
            std::printf("%5d  no        %s\n", fr.index, report ? report->rejection : report.error().reason);
            result.frames.push_back(rf);
            continue;
        }
        auto exported = result_frame_from_curve(result_path, i, fr.index, model->curve, model->arc_length,
                                                config->result_samples);
        if (!exported) {
            std::fprintf(stderr, "suturebox demo: %s\n", exported.error().message().c_str());
            return kExitInternal;
        }
        double e_sum = 0.0, e_max = 0.0;
        for (Eigen::Index k = 0; k < exported->curve.rows(); ++k) {
            const double e = distance_to_polyline(exported->curve.row(k).transpose(), fr.gt_curve);
            e_sum += e;
            e_max = std::max(e_max, e);
        }
        const double e_mean = e_sum / static_cast<double>(exported->curve.rows());
        std::printf("%5d  yes       %7d  %14.3f  %13.3f  %13.3f  %12.3f\n", fr.index, report->matches,
                    report->mean_reprojection_error_px, report->max_reprojection_error_px, e_mean, e_max);
        ++accepted;
        error_sum += e_mean;
        error_max = std::max(error_max, e_max);
        reproj_sum += report->mean_reprojection_error_px;
        result.frames.push_back(std::move(*exported));
    }
    if (auto s = write_result_file(result_path, result); !s) {
        std::fprintf(stderr, "suturebox demo: %s\n", s.error().message().c_str());
        return kExitBadInput;
    }
    const int n = static_cast<int>(reader->frame_count());
    const double mean_error = accepted > 0 ? error_sum / accepted : 0.0;
    std::printf("\nsequence: %s (%d frames)\nresult: %s\n", reader->sequence_file().c_str(), n, result_path.c_str());
    std::printf("accepted %d/%d frames; mean reprojection error %.3f px; 3D error vs ground truth: mean %.3f mm, max %.3f mm\n",
                accepted, n, accepted > 0 ? reproj_sum / accepted : 0.0, mean_error, error_max);
    const bool pass = accepted == n && mean_error <= max_error_mm;
    std::printf("demo: %s (needs every frame accepted and mean 3D error <= %.3f mm)\n", pass ? "PASS" : "FAIL", max_error_mm);
    return pass ? kExitOk : kExitFailed;
}

} // namespace sb::app
