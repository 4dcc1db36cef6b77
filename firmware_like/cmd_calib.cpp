// `suturebox calib CALIB.yml [--units m|cm|mm]`: what a lab engineer runs
// first on a new rig: loads the calibration exactly as the pipeline will,
// and prints the rectified geometry the tracker will work with.
#include <cstdio>

#include "cli_args.hpp"
#include "commands.hpp"
#include "suturebox/geometry/rectified_stereo.hpp"
#include "suturebox/io/calibration_file.hpp"

namespace sb::app {

int run_calib(const Args& in) {
    Args args = in;
    if (take_flag(args, "--help")) {
        std::printf("usage: suturebox calib CALIB.yml [--units m|cm|mm]\n"
                    "  Loads and checks a stereo calibration (OpenCV naming) and prints its\n"
                    "  zero-disparity rectification. --units is the unit of T (default m).\n");
        return kExitOk;
    }
    bool bad = false;
    const auto units_text = take_option(args, "--units", bad);
    if (bad || args.size() != 1) {
        std::fprintf(stderr, "usage: suturebox calib CALIB.yml [--units m|cm|mm]\n");
        return kExitBadInput;
    }
    const auto units = parse_length_unit(units_text.value_or("m"));
    if (!units) {
        std::fprintf(stderr, "suturebox calib: --units must be m, cm or mm (got '%s')\n", units_text->c_str());
        return kExitBadInput;
    }
    auto file = load_stereo_calibration(args[0], *units);
    if (!file) {
        std::fprintf(stderr, "suturebox calib: %s\n", file.error().message().c_str());
        return kExitBadInput;
    }
    auto stereo = RectifiedStereo::from_projections(file->rectification.P1, file->rectification.P2);
    if (!stereo) {
        std::fprintf(stderr, "suturebox calib: %s: the rectification is not a horizontal rectified pair: %s\n",
                     args[0].c_str(), stereo.error().reason);
        return kExitBadInput;
    }
    const auto u = std::string(to_string(*units));
    std::printf("calibration: %s\n", args[0].c_str());
    std::printf("image size: %d x %d\n", file->calibration.width, file->calibration.height);
    std::printf("rectification: %s\n", file->rectification_from_file ? "from the file" : "computed (zero disparity)");
    std::printf("rectified focal length: fx %.6f px, fy %.6f px\n", stereo->fx(), stereo->fy());
    std::printf("rectified principal point: left (%.6f, %.6f) right (%.6f, %.6f) px\n", stereo->cx_left(), stereo->cy(),
                stereo->cx_right(), stereo->cy());
    std::printf("baseline: %.6f %s\n", stereo->baseline(), u.c_str());
    return kExitOk;
}

} // namespace sb::app
