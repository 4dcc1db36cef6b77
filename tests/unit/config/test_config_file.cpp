#include <catch2/catch.hpp>

#include <filesystem>
#include <fstream>
#include <string>

#include "suturebox/io/config_file.hpp"
#include "temp_dir.hpp"

namespace {
std::string write_temp(const std::string& name, const std::string& text) {
    static const sb::test::TempDir dir("sb-test-config");
    const auto path = dir.file(name);
    std::ofstream(path) << text;
    return path;
}
bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }
} // namespace

TEST_CASE("config values are read with their type and range") {
    const auto path = write_temp("good.yml", "%YAML:1.0\nloop:\n  rate_hz: 10\n  budget_ms: 80.5\nmode: sim\n");
    auto cfg = sb::ConfigFile::open(path);
    REQUIRE(cfg.has_value());
    CHECK(*cfg->integer("loop.rate_hz", 1, 1000) == 10);
    CHECK(*cfg->real("loop.budget_ms", 0, 1000) == Approx(80.5));
    CHECK(*cfg->choice("mode", {"sim", "rig"}) == "sim");
    CHECK(*cfg->real_or("loop.missing", 2.0, 0, 5) == 2.0);
    CHECK(cfg->has("loop"));
    CHECK_FALSE(cfg->has("loop.rate_hz.deeper"));
}

TEST_CASE("a bad config value names the file and the key and the problem") {
    const auto path = write_temp("bad.yml", "%YAML:1.0\nloop:\n  rate_hz: 5000\n  name: fast\nmode: moon\n");
    auto cfg = sb::ConfigFile::open(path);
    REQUIRE(cfg.has_value());

    auto out_of_range = cfg->integer("loop.rate_hz", 1, 1000);
    REQUIRE_FALSE(out_of_range.has_value());
    const auto m1 = out_of_range.error().message();
    CHECK(contains(m1, path));
    CHECK(contains(m1, "loop.rate_hz"));
    CHECK(contains(m1, "outside"));

    auto missing = cfg->real("loop.budget_ms", 0, 1);
    REQUIRE_FALSE(missing.has_value());
    CHECK(contains(missing.error().message(), "missing"));

    auto wrong_type = cfg->integer("loop.name", 0, 1);
    REQUIRE_FALSE(wrong_type.has_value());
    CHECK(contains(wrong_type.error().message(), "not an integer"));

    auto not_allowed = cfg->choice("mode", {"sim", "rig"});
    REQUIRE_FALSE(not_allowed.has_value());
    CHECK(contains(not_allowed.error().message(), "'moon' is not one of: sim, rig"));

    auto present_but_wrong = cfg->integer_or("loop.rate_hz", 10, 1, 100);
    CHECK_FALSE(present_but_wrong.has_value());
}

TEST_CASE("a missing or malformed config file is an error value") {
    auto missing = sb::ConfigFile::open("/nonexistent/rig.yml");
    REQUIRE_FALSE(missing.has_value());
    CHECK(contains(missing.error().message(), "/nonexistent/rig.yml: no such file"));

    const auto path = write_temp("broken.yml", "%YAML:1.0\nloop: [1, 2\n  rate: {\n");
    auto broken = sb::ConfigFile::open(path);
    REQUIRE_FALSE(broken.has_value());
    CHECK(contains(broken.error().message(), path));
}
