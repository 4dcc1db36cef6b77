#pragma once
// Test harness of the simulated PSM: a lockstep host loop (advance the world,
// poll, heartbeat) on explicit timestamps.
#include <catch2/catch.hpp>

#include <cstdint>
#include <memory>

#include "suturebox/sim/sim_psm.hpp"

namespace sb::sim::test {

using hal::LinkState;
using hal::OperatingState;
using hal::Pose;
using hal::Timestamp;

inline constexpr std::int64_t kMs = 1'000'000;

inline Pose pose_at(double x, double y, double z,
                    const Eigen::Quaterniond& q = Eigen::Quaterniond::Identity()) {
    Pose p;
    p.position = Eigen::Vector3d(x, y, z);
    p.orientation = q;
    return p;
}

struct Harness {
    std::unique_ptr<SimPsm> psm;
    Timestamp now{};
    LinkState link{};
    bool send_heartbeats = true;

    explicit Harness(const PsmConfig& config = PsmConfig{}) : now(config.start) {
        auto made = SimPsm::create(config);
        REQUIRE(made.has_value());
        psm = std::move(*made);
        REQUIRE(psm->open().has_value());
    }

    /// One host cycle of `dt_ns`: the world advances, then the host polls and
    /// sends its heartbeat. Returns false if a call failed (no Catch macro in
    /// the loop: the allocation test runs this too).
    bool step(std::int64_t dt_ns = kMs) noexcept {
        now = now + dt_ns;
        if (!psm->advance(now)) return false;
        link = psm->poll(now);
        if (send_heartbeats && !psm->heartbeat(now)) return false;
        return true;
    }
    bool run_for(std::int64_t duration_ns, std::int64_t dt_ns = kMs) noexcept {
        const Timestamp end = now + duration_ns;
        while (now < end)
            if (!step(dt_ns)) return false;
        return true;
    }
    /// Steps until the host sees `state` and not busy; false after `limit_ns`.
    bool run_until(OperatingState state, std::int64_t limit_ns = 10'000 * kMs) noexcept {
        const Timestamp end = now + limit_ns;
        while (now < end) {
            if (!step()) return false;
            if (link.operating_state == state && !link.is_busy) return true;
        }
        return false;
    }
    void enable() {
        REQUIRE(psm->enable().has_value());
        REQUIRE(run_until(OperatingState::enabled));
    }
};

} // namespace sb::sim::test
