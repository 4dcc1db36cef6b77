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
    CHECK(contains(missing.error().message(), "/nonexistent/rig.yml: cannot open: no such file"));

    const auto path = write_temp("broken.yml", "%YAML:1.0\nloop: [1, 2\n  rate: {\n");
    auto broken = sb::ConfigFile::open(path);
    REQUIRE_FALSE(broken.has_value());
    CHECK(contains(broken.error().message(), path));
}

TEST_CASE("a config integer beyond 32 bits is out of range instead of truncated") {
    // OpenCV 4.6 keeps ints as 32 bits: 4294967396 = 2^32 + 100 would read as 100.
    const auto path = write_temp("wide.yml",
                                 "%YAML:1.0\nloop:\n  rate_hz: 4294967396\n  budget_ms: 4294967396\n"
                                 "  neg: -4294967196\n  huge: 99999999999999999999\n  name: \"4294967396\"\n"
                                 "  note: \"a: 5 b\"\n  ok: 10 # rate: 4294967396\n");
    auto cfg = sb::ConfigFile::open(path);
    REQUIRE(cfg.has_value());

    auto rate = cfg->integer("loop.rate_hz", 1, 1000);
    REQUIRE_FALSE(rate.has_value());
    CHECK(rate.error().file == path);
    CHECK(rate.error().key == "loop.rate_hz");
    CHECK(contains(rate.error().problem, "4294967396 is outside [1, 1000]"));
    CHECK_FALSE(cfg->integer_or("loop.rate_hz", 10, 1, 1000).has_value());

    auto neg = cfg->integer("loop.neg", -1000, 1000);
    REQUIRE_FALSE(neg.has_value());
    CHECK(contains(neg.error().problem, "-4294967196 is outside"));

    auto huge = cfg->integer("loop.huge", 0, 1000);
    REQUIRE_FALSE(huge.has_value());
    CHECK(huge.error().key == "loop.huge");
    CHECK(contains(huge.error().problem, "does not fit in 64 bits"));

    // An integer is a real too, with all its digits.
    CHECK(*cfg->real("loop.budget_ms", 0, 1e10) == 4294967396.0);
    CHECK_FALSE(cfg->real("loop.budget_ms", 0, 1000).has_value());

    // Quoted values stay strings; comments are left alone.
    CHECK(*cfg->text("loop.name") == "4294967396");
    CHECK(contains(cfg->integer("loop.name", 0, 1).error().problem, "not an integer"));
    CHECK(*cfg->text("loop.note") == "a: 5 b");
    CHECK(*cfg->integer("loop.ok", 1, 100) == 10);
    CHECK(contains(cfg->text("loop.ok").error().problem, "not a string"));
}
