// See tailshorten_bench.hpp.
#include "tailshorten_bench.hpp"

#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

#include "suturebox/nurbs/fit.hpp"
#include "suturebox/tailshorten/tail_shortening.hpp"

namespace sb::bench {

namespace {

/// A taut needle side from (10, 20, 80) straight to the wound at the origin, then 60 mm of tail along -x.
bool taut_model(recon::ThreadCurve3d& out) {
    std::vector<Eigen::Vector3d> pts;
    const Eigen::Vector3d needle(10.0, 20.0, 80.0);
    for (int i = 0; i < 120; ++i) pts.push_back(needle * (1.0 - static_cast<double>(i) / 120.0));
    for (int i = 0; i <= 200; ++i) pts.push_back(Eigen::Vector3d(-60.0 * i / 200.0, 0.0, 0.0));
    auto fitter = std::make_unique<nurbs::CurveFitter<3, recon::kThreadControlPoints, 400>>();
    nurbs::FitOptions o;
    o.num_control_points = recon::kThreadControlPoints;
    o.knot_turn_weight = 2.0;
    return static_cast<bool>(fitter->fit(pts, o, out));
}

tail::StepInputs inputs(std::int64_t now_ns, const recon::ThreadCurve3d* model, std::uint64_t count, double z) {
    tail::StepInputs in;
    in.now = hal::Timestamp{now_ns};
    in.model = model;
    in.model_capture = hal::Timestamp{now_ns - 50'000'000};
    in.model_count = count;
    in.arm.valid = true;
    in.arm.state = hal::OperatingState::enabled;
    in.arm.homed = true;
    in.arm.pose.position = Eigen::Vector3d(10.0, 30.0, z);
    in.arm.measured_at = hal::Timestamp{now_ns - 1'000'000};
    return in;
}

} // namespace

std::vector<CaseResult> run_tailshorten_benchmarks() {
    std::vector<CaseResult> results;
    static recon::ThreadCurve3d model;
    if (!taut_model(model)) {
        std::fprintf(stderr, "suturebox bench: tailshorten cases FAILED: the model's fit failed\n");
        CaseResult r;
        r.name = "tailshorten_localize_wound";
        r.note = "FAILED: the model's fit failed";
        results.push_back(r);
        return results;
    }
    {
        static tail::ModelSamples samples;
        bool found = true;
        CaseResult r = time_case("tailshorten_localize_wound", "160 samples of a 32-control-point model, the wound search",
                                 20, 500, [&] {
                                     tail::sample_model(model, Eigen::Isometry3d::Identity(), samples);
                                     found = found && tail::localize_wound(samples, tail::LocalizeParams{}).found;
                                 });
        if (!found) r.note = "FAILED: the wound was not found";
        results.push_back(r);
    }
    {
        // Drive a machine into lift once (start, the arm ready, three steady models).
        static tail::TailShorteningMachine lifting{tail::TailShorteningConfig{}};
        std::uint64_t count = 0;
        std::int64_t t = 0;
        tail::StepInputs start = inputs(t, &model, ++count, 50.0);
        start.command = tail::OperatorCommand::start;
        lifting.step(start);
        for (int i = 0; i < 4; ++i) lifting.step(inputs(t += 100'000'000, &model, ++count, 50.0));
        if (lifting.state() != tail::State::lift) {
            CaseResult r;
            r.name = "tailshorten_fsm_step_lift";
            r.note = std::string("FAILED: the machine is in ") + tail::to_string(lifting.state()) + ", not lift";
            results.push_back(r);
            return results;
        }
        static tail::TailShorteningMachine m{tail::TailShorteningConfig{}};
        const std::int64_t t_lift = t;
        std::uint64_t c = count;
        CaseResult r = time_case(
            "tailshorten_fsm_step_lift", "one step in lift on a new taut model: checks, localisation, the target", 20, 500,
            [&] { m = lifting; }, [&] { m.step(inputs(t_lift + 100'000'000, &model, ++c, 50.5)); });
        results.push_back(r);
    }
    return results;
}

} // namespace sb::bench
