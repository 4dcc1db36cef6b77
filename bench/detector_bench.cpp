// See detector_bench.hpp. The detector, the images and the output buffers
// are made outside the timed lambdas; each lambda runs one detect_full, or
// detect_along on the left and the right image.
#include "detector_bench.hpp"

#include <cmath>
#include <filesystem>
#include <memory>

#include "suturebox/core/image.hpp"
#include "suturebox/detection/network_detector.hpp"

namespace sb::bench {

namespace {

volatile int g_sink = 0;
constexpr int kW = 1280, kH = 720;

/// A red background with texture and a light curved thread across it.
void fill_scene(ImageBuffer& img, double phase) {
    for (int y = 0; y < kH; ++y) {
        std::uint8_t* row = img.view().row(y);
        for (int x = 0; x < kW; ++x) {
            std::uint8_t* p = row + 3 * x;
            p[0] = static_cast<std::uint8_t>(150 + (x * 7 + y * 3) % 40);
            p[1] = static_cast<std::uint8_t>(30 + (x * 5 + y * 11) % 30);
            p[2] = static_cast<std::uint8_t>(35 + (x + y) % 20);
            if (std::abs(y - (360.0 + 150.0 * std::sin(x * 0.006 + phase))) < 2.0) p[0] = 225, p[1] = 210, p[2] = 180;
        }
    }
}

/// The thread's predicted projection: 1100 px of polyline, 0 -> 1100 in x.
std::vector<float> prediction(double phase) {
    std::vector<float> xy;
    for (int x = 100; x <= 1200; x += 25) {
        xy.push_back(static_cast<float>(x));
        xy.push_back(static_cast<float>(360.0 + 150.0 * std::sin(x * 0.006 + phase)));
    }
    return xy;
}

CaseResult failed_case(const char* name, const std::string& why) {
    CaseResult r;
    r.name = name;
    r.note = why;
    return r; // runs = 0: the report counts it as a failure
}

/// Moves the counted OpenCV forward allocations out of `r.allocations`.
void split_allocations(CaseResult& r, std::uint64_t forwards_per_run, std::uint64_t per_forward) {
    const std::uint64_t dnn = forwards_per_run * per_forward * static_cast<std::uint64_t>(r.runs);
    if (r.allocations >= dnn) {
        r.allocations -= dnn;
        r.opencv_dnn_allocations = dnn;
    }
}

} // namespace

std::vector<CaseResult> run_detector_benchmarks(const DetectorBenchSettings& settings, const std::string& source_dir) {
    std::vector<CaseResult> results;
    std::string model = settings.model_path;
    std::error_code ec;
    const bool real = std::filesystem::is_regular_file(model, ec);
    if (!real) model = source_dir + "/tests/data/detector/thread-unet.yml";

    detect::NetworkDetectorConfig config;
    config.model_path = model;
    config.width = kW;
    config.height = kH;
    config.threads = settings.threads;
    config.tracking_tiles = settings.tracking_tiles;
    config.full_pass_rows = settings.full_pass_rows;
    auto created = detect::NetworkDetector::create(config);
    if (!created) {
        const std::string why = "model: " + model + ": " + created.error().message();
        results.push_back(failed_case("detector_full_1280x720", why));
        results.push_back(failed_case("detector_along_stereo_1280x720", why));
        return results;
    }
    detect::NetworkDetector& det = **created;
    const auto& m = det.model();

    ImageBuffer left(kW, kH, PixelFormat::rgb8), right(kW, kH, PixelFormat::rgb8);
    fill_scene(left, 0.0);
    fill_scene(right, 0.05);
    ImageBuffer prob_l(kW, kH, PixelFormat::gray8), obs_l(kW, kH, PixelFormat::gray8);
    ImageBuffer prob_r(kW, kH, PixelFormat::gray8), obs_r(kW, kH, PixelFormat::gray8);
    const detect::DetectionView out_l{prob_l.view(), obs_l.view()}, out_r{prob_r.view(), obs_r.view()};
    const std::vector<float> pred_l = prediction(0.0), pred_r = prediction(0.05);

    // OpenCV's own allocations per forward (fixed after the warm-up).
    (void)det.forward_allocation_probe();
    std::uint64_t per_forward = 0, pool_per_forward = 0;
    {
        diag::AllocCounterScope scope;
        g_sink = det.forward_allocation_probe().has_value();
        per_forward = scope.process_allocations();
        pool_per_forward = scope.pool_allocations();
    }

    const std::string tiles = "tile " + std::to_string(m.tile) + ", batch " + std::to_string(m.batch) + ", margin " +
                              std::to_string(m.margin) + ", " + std::to_string(settings.threads) + " OpenCV threads (" +
                              settings.config_path + ")";
    const std::string dnn = "; OpenCV dnn forward: " + std::to_string(pool_per_forward) + " allocations served by the pool (" +
                            std::to_string(det.pool_bytes_per_forward()) + " B), " + std::to_string(per_forward) +
                            " from the heap (reported apart)";
    const std::string which = std::string("model: ") + model + (real ? "" : " (the tiny test fixture, not the real U-Net)");

    const std::uint64_t full_forwards = static_cast<std::uint64_t>(det.full_batches());
    const std::string full_work = det.full_pass_rows() > 0
                                      ? std::to_string(full_forwards) + " strips of " + std::to_string(kW) + "x" +
                                            std::to_string(det.full_pass_rows()) + ", one per forward"
                                      : std::to_string(det.planner().grid().size()) + " tiles in " +
                                            std::to_string(full_forwards) + " forwards";
    CaseResult full = time_case("detector_full_1280x720", which + "; " + full_work + ", " + tiles + dnn,
                                1, 5, [&] { g_sink = det.detect_full(left.view(), out_l).has_value(); });
    split_allocations(full, full_forwards, per_forward);
    results.push_back(full);

    const std::uint64_t along_forwards = 2 * static_cast<std::uint64_t>(det.tracking_batches());
    CaseResult along = time_case(
        "detector_along_stereo_1280x720",
        which + "; left + right detect_along, " + std::to_string(det.tracking_tiles()) + " tiles each (" +
            std::to_string(along_forwards) + " forwards in all), " + tiles + dnn,
        3, 30, [&] {
            g_sink = det.detect_along(left.view(), {pred_l.data(), static_cast<int>(pred_l.size() / 2)}, out_l).has_value();
            g_sink = det.detect_along(right.view(), {pred_r.data(), static_cast<int>(pred_r.size() / 2)}, out_r).has_value();
        });
    split_allocations(along, along_forwards, per_forward);
    results.push_back(along);
    return results;
}

} // namespace sb::bench
