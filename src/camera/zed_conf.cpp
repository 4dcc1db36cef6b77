#include "suturebox/camera/zed_conf.hpp"

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>

#include "suturebox/geometry/rotation.hpp"

namespace sb::camera {

namespace {

std::string trim(const std::string& s) {
    const auto a = s.find_first_not_of(" \t\r");
    if (a == std::string::npos) return "";
    const auto b = s.find_last_not_of(" \t\r");
    return s.substr(a, b - a + 1);
}

} // namespace

LoadResult<StereoCalibration> read_zed_conf(const std::string& path, const std::string& resolution) {
    int width = 0, height = 0;
    if (resolution == "HD") width = 1280, height = 720;
    else if (resolution == "FHD") width = 1920, height = 1080;
    else if (resolution == "2K") width = 2208, height = 1242;
    else if (resolution == "VGA") width = 672, height = 376;
    else return load_fail(path, "", "unknown resolution '" + resolution + "' (HD, FHD, 2K or VGA)");
    std::ifstream in(path);
    if (!in) return load_fail(path, "", "cannot open the file");
    std::map<std::string, std::map<std::string, std::string>> ini;
    std::string line, section;
    int number = 0;
    while (std::getline(in, line)) {
        ++number;
        line = trim(line.substr(0, line.find_first_of("#;")));
        if (line.empty()) continue;
        if (line.front() == '[') {
            if (line.back() != ']') return load_fail(path, "line " + std::to_string(number), "a section header without ']'");
            section = trim(line.substr(1, line.size() - 2));
            continue;
        }
        const auto eq = line.find('=');
        if (eq == std::string::npos) return load_fail(path, "line " + std::to_string(number), "expected key=value");
        ini[section][trim(line.substr(0, eq))] = trim(line.substr(eq + 1));
    }
    const auto value = [&](const std::string& sec, const std::string& key, bool required, double fallback) -> LoadResult<double> {
        const auto s = ini.find(sec);
        if (s == ini.end() || s->second.find(key) == s->second.end()) {
            if (!required) return fallback;
            return load_fail(path, sec + "." + key, "missing");
        }
        const std::string& text = s->second.at(key);
        std::istringstream is(text);
        double v = 0.0;
        std::string rest;
        if (!(is >> v) || (is >> rest) || !std::isfinite(v)) return load_fail(path, sec + "." + key, "'" + text + "' is not a number");
        return v;
    };
    StereoCalibration c;
    c.width = width;
    c.height = height;
    c.units = LengthUnit::mm;
    for (int cam = 0; cam < 2; ++cam) {
        const std::string sec = (cam == 0 ? "LEFT_CAM_" : "RIGHT_CAM_") + resolution;
        double k[9];
        const char* keys[] = {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2", "k3"};
        for (int i = 0; i < 9; ++i) {
            auto v = value(sec, keys[i], i < 8, 0.0);
            if (!v) return Unexpected<LoadError>{v.error()};
            k[i] = *v;
        }
        if (!(k[0] > 0.0) || !(k[1] > 0.0)) return load_fail(path, sec + ".fx", "focal lengths must be positive");
        Eigen::Matrix3d K;
        K << k[0], 0, k[2], 0, k[1], k[3], 0, 0, 1;
        (cam == 0 ? c.K1 : c.K2) = K;
        (cam == 0 ? c.D1 : c.D2) = {k[4], k[5], k[6], k[7], k[8]};
    }
    double st[6];
    const std::string keys[] = {"Baseline", "TY", "TZ", "RX_" + resolution, "CV_" + resolution, "RZ_" + resolution};
    for (int i = 0; i < 6; ++i) {
        auto v = value("STEREO", keys[i], i == 0, 0.0);
        if (!v) return Unexpected<LoadError>{v.error()};
        st[i] = *v;
    }
    if (!(st[0] > 0.0)) return load_fail(path, "STEREO.Baseline", "must be positive (mm)");
    c.T = Eigen::Vector3d(-st[0], st[1], st[2]);
    c.R = geo::rotation_matrix(Eigen::Vector3d(st[3], st[4], st[5]));
    return c;
}

} // namespace sb::camera
