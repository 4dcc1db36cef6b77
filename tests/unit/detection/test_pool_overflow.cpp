// A pool too small for OpenCV dnn's forward: the overflow went to the heap
// silently (counted, and caught only by an allocation test). It is now the
// forward's error, which the perception group returns to the loop and the
// supervisor latches (issue 25); at start-up the detector's pooled warm-up
// forward fails the same way, so a pool too small is refused before the
// cycle. A binary of its own: the pool is reserved once per process, and
// this one exhausts it on purpose.
#include <catch2/catch.hpp>

#include <cstdlib>
#include <string>
#include <vector>

#include "suturebox/core/image.hpp"
#include "suturebox/detection/network_detector.hpp"
#include "suturebox/diagnostics/alloc_counter.hpp"

TEST_CASE("network detector: a forward that overflows the allocation pool fails, and says so") {
    if (!sb::diag::pool_supported()) {
        WARN("no allocation pool in this build (sanitizer): nothing to overflow");
        return;
    }
    REQUIRE(sb::diag::reserve_pool(std::size_t{32} << 20) == sb::diag::PoolReserveResult::ok);
    sb::detect::NetworkDetectorConfig c;
    c.model_path = std::string(SB_DETECTOR_TEST_DIR) + "/thread-unet.yml";
    c.width = 160;
    c.height = 120;
    c.tracking_tiles = 8;
    auto d = sb::detect::NetworkDetector::create(c);
    if (!d) FAIL(d.error().message());
    sb::detect::NetworkDetector& det = **d;
    REQUIRE(det.uses_pool());
    sb::ImageBuffer image(160, 120, sb::PixelFormat::rgb8), prob(160, 120, sb::PixelFormat::gray8),
        observed(160, 120, sb::PixelFormat::gray8);
    REQUIRE(det.detect_full(image.view(), {prob.view(), observed.view()}));

    // Something else holds the whole pool (blocks of every size it has, so
    // no class has a free block left for the forward).
    std::vector<void*> held;
    {
        const sb::diag::PoolAllocationScope pool;
        for (std::size_t size = std::size_t{4} << 20; size >= 16; size /= 2)
            for (int i = 0; i < 100000; ++i) {
                void* p = std::malloc(size);
                if (!sb::diag::pool_contains(p)) {
                    std::free(p); // an overflow: this size has no room left
                    break;
                }
                held.push_back(p);
            }
    }
    const auto overflows = sb::diag::pool_overflow_count();
    const auto s = det.detect_full(image.view(), {prob.view(), observed.view()});
    const auto overflowed = sb::diag::pool_overflow_count() - overflows;
    for (void* p : held) std::free(p);
    CHECK(overflowed > 0);
    REQUIRE_FALSE(s);
    CHECK(s.error().code == sb::Errc::capacity_exceeded);
    CHECK(std::string(s.error().reason).find("allocation pool overflowed") != std::string::npos);
    CHECK(det.pool_overflowed_forwards() >= 1);
    // The pool given back, the next forward is served again.
    CHECK(det.detect_full(image.view(), {prob.view(), observed.view()}));
}
