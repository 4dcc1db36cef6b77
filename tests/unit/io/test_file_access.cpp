// The file rules of the binary (file_access.hpp): inputs are regular files
// read without blocking and bounded before parsing; outputs never destroy
// what suturebox did not write, and every write error is an error.
#include <catch2/catch.hpp>

#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "suturebox/io/calibration_file.hpp"
#include "suturebox/io/config_file.hpp"
#include "suturebox/io/file_access.hpp"
#include "suturebox/io/pnm.hpp"
#include "suturebox/io/result_file.hpp"
#include "suturebox/io/sequence.hpp"
#include "temp_dir.hpp"

using Catch::Matchers::Contains;
namespace fs = std::filesystem;

namespace {

std::string slurp(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    std::ostringstream s;
    s << f.rdbuf();
    return s.str();
}

void put(const std::string& path, const std::string& text) { std::ofstream(path, std::ios::binary) << text; }

/// Names in `dir` that start with '.' (temporaries and build folders).
int hidden_entries(const fs::path& dir) {
    int n = 0;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.path().filename().string().front() == '.') ++n;
    return n;
}

std::string repeat(const std::string& s, int n) {
    std::string out;
    for (int i = 0; i < n; ++i) out += s;
    return out;
}

} // namespace

TEST_CASE("structured text nested deeper than any format needs is refused before OpenCV parses it") {
    sb::test::TempDir dir("sb-files");
    // ~40,000 levels overflowed OpenCV's recursive parser (SIGSEGV); each
    // shape of nesting is caught, in every reader.
    const std::string flow = "%YAML:1.0\n---\nformat: " + repeat("[", 40000) + repeat("]", 40000) + "\n";
    const std::string dashes = "%YAML:1.0\n---\nframes:\n" + repeat("- ", 40000) + "x\n";
    std::string nest = "%YAML:1.0\n---\n";
    for (int i = 0; i < 200; ++i) nest += std::string(static_cast<std::size_t>(i), ' ') + "k" + std::to_string(i) + ":\n";
    const std::string indented = nest;
    const std::string xml = "<?xml version=\"1.0\"?>\n<opencv_storage>" + repeat("<a>", 40000) + "</opencv_storage>\n";
    const std::string json = "{ \"a\": " + repeat("[", 40000) + repeat("]", 40000) + " }\n";
    for (const std::string* text : {&flow, &dashes, &indented, &xml, &json}) {
        put(dir.file("deep.yml"), *text);
        auto r = sb::read_structured_text(dir.file("deep.yml"));
        REQUIRE_FALSE(r);
        CHECK_THAT(r.error().message(), Contains(dir.file("deep.yml")) && Contains("levels deep"));
        // The same file through each reader of the binary.
        CHECK_FALSE(sb::ConfigFile::open(dir.file("deep.yml")));
        CHECK_FALSE(sb::load_stereo_calibration(dir.file("deep.yml"), sb::LengthUnit::mm));
        CHECK_FALSE(sb::read_result_file(dir.file("deep.yml")));
        CHECK_FALSE(sb::read_sequence_yml(dir.file("deep.yml")));
    }
}

TEST_CASE("every structured file the project ships is within the bounds") {
    const fs::path root = SB_SOURCE_DIR;
    int checked = 0;
    for (const char* folder : {"firmware_like/config", "models", "tests/data"}) {
        for (const auto& e : fs::recursive_directory_iterator(root / folder)) {
            const std::string ext = e.path().extension().string();
            if (!e.is_regular_file() || (ext != ".yml" && ext != ".yaml" && ext != ".xml" && ext != ".json")) continue;
            auto r = sb::read_structured_text(e.path().string());
            INFO(e.path().string());
            // A fixture may be deliberately broken, never deliberately deep.
            if (!r) CHECK_THAT(r.error().problem, !Contains("levels deep"));
            ++checked;
        }
    }
    CHECK(checked > 20);
}

TEST_CASE("a named pipe, a device or a folder given as an input is refused by name without blocking") {
    sb::test::TempDir dir("sb-files");
    const std::string fifo = dir.file("frame.ppm");
    REQUIRE(::mkfifo(fifo.c_str(), 0600) == 0);
    // Each of these blocked in open() forever before.
    auto text = sb::read_structured_text(fifo);
    REQUIRE_FALSE(text);
    CHECK_THAT(text.error().message(), Contains(fifo) && Contains("named pipe"));
    auto pnm = sb::read_pnm_info(fifo, sb::PnmAccept::gray_or_rgb);
    REQUIRE_FALSE(pnm);
    CHECK_THAT(pnm.error().message(), Contains(fifo) && Contains("named pipe"));
    auto dev = sb::read_input_file("/dev/zero", 1024);
    REQUIRE_FALSE(dev);
    CHECK_THAT(dev.error().message(), Contains("/dev/zero") && Contains("character device"));
    auto folder = sb::ConfigFile::open(dir.path.string());
    REQUIRE_FALSE(folder);
    CHECK_THAT(folder.error().message(), Contains("is a directory"));
    auto missing = sb::read_input_file(dir.file("none.yml"), 1024);
    REQUIRE_FALSE(missing);
    CHECK_THAT(missing.error().message(), Contains("no such file"));
    put(dir.file("big.yml"), std::string(2048, 'x'));
    auto big = sb::read_input_file(dir.file("big.yml"), 1024);
    REQUIRE_FALSE(big);
    CHECK_THAT(big.error().message(), Contains("2048 bytes"));
}

TEST_CASE("an output file replaces only a file of its own kind, and never an input") {
    sb::test::TempDir dir("sb-files");
    const std::string out = dir.file("result.yml");
    REQUIRE(sb::write_output_file(out, "KIND one\n", "KIND"));
    CHECK(slurp(out) == "KIND one\n");
    REQUIRE(sb::write_output_file(out, "KIND two\n", "KIND"));
    CHECK(slurp(out) == "KIND two\n");
    // A file of another kind (a recording's sequence.yml, an image) stays.
    put(dir.file("sequence.yml"), "%YAML:1.0\n---\nformat: suture-seq\n");
    auto other = sb::write_output_file(dir.file("sequence.yml"), "KIND three\n", "KIND");
    REQUIRE_FALSE(other);
    CHECK_THAT(other.error().message(), Contains("sequence.yml") && Contains("refusing to replace it"));
    CHECK(slurp(dir.file("sequence.yml")) == "%YAML:1.0\n---\nformat: suture-seq\n");
    // Not a regular file: a folder, a FIFO, a device (as root, a rename over
    // /dev/full would have replaced the device node).
    auto folder = sb::write_output_file(dir.path.string(), "KIND\n", "KIND");
    REQUIRE_FALSE(folder);
    CHECK_THAT(folder.error().message(), Contains("a directory"));
    REQUIRE(::mkfifo(dir.file("pipe").c_str(), 0600) == 0);
    auto fifo = sb::write_output_file(dir.file("pipe"), "KIND\n", "KIND");
    REQUIRE_FALSE(fifo);
    CHECK_THAT(fifo.error().message(), Contains("named pipe"));
    auto full = sb::write_output_file("/dev/full", "KIND\n", "KIND");
    REQUIRE_FALSE(full);
    CHECK_THAT(full.error().message(), Contains("/dev/full") && Contains("character device"));
    // Another spelling of an input is the input.
    auto input = sb::check_output_file(dir.path.string() + "/./result.yml", "KIND", {out});
    REQUIRE_FALSE(input);
    CHECK_THAT(input.error().message(), Contains("is the command's input"));
    auto no_folder = sb::write_output_file(dir.file("no/such/x.yml"), "KIND\n", "KIND");
    REQUIRE_FALSE(no_folder);
    CHECK_THAT(no_folder.error().message(), Contains("does not exist"));
    CHECK(hidden_entries(dir.path) == 0); // no temporary left behind
}

TEST_CASE("a write error is returned and leaves neither a cut file nor a temporary") {
    sb::test::TempDir dir("sb-files");
    const std::string out = dir.file("result.yml");
    put(out, "KIND old\n");
    // A file size limit makes write() fail with EFBIG, as a full disk fails
    // with ENOSPC; the child ignores SIGXFSZ so that the write returns.
    const pid_t child = ::fork();
    REQUIRE(child >= 0);
    if (child == 0) {
        std::signal(SIGXFSZ, SIG_IGN);
        rlimit lim{4096, 4096};
        ::setrlimit(RLIMIT_FSIZE, &lim);
        auto r = sb::write_output_file(out, "KIND " + std::string(100000, 'x'), "KIND");
        const bool named = !r && r.error().message().find("write error") != std::string::npos &&
                           r.error().message().find(out) != std::string::npos;
        ::_exit(named ? 0 : 1);
    }
    int status = 0;
    REQUIRE(::waitpid(child, &status, 0) == child);
    REQUIRE(WIFEXITED(status));
    CHECK(WEXITSTATUS(status) == 0);
    CHECK(slurp(out) == "KIND old\n"); // the old file, whole
    CHECK(hidden_entries(dir.path) == 0);
}

TEST_CASE("an output folder replaces only a folder suturebox wrote, and only when it holds nothing else") {
    sb::test::TempDir dir("sb-files");
    const std::string out = dir.file("seq");
    {
        auto folder = sb::OutputFolder::begin(out);
        REQUIRE(folder);
        CHECK_FALSE(fs::exists(out)); // built beside, not in place
        put(folder->build_path() + "/a.txt", "first");
        fs::create_directories(folder->build_path() + "/sub");
        put(folder->build_path() + "/sub/b.txt", "first");
        REQUIRE(folder->commit());
    }
    CHECK(slurp(out + "/a.txt") == "first");
    CHECK_THAT(slurp(out + "/" + sb::kOutputManifestName), Contains("a.txt") && Contains("sub/b.txt"));
    {
        // Run again: the folder is ours and holds only what we wrote.
        auto folder = sb::OutputFolder::begin(out);
        REQUIRE(folder);
        put(folder->build_path() + "/a.txt", "second");
        REQUIRE(folder->commit());
    }
    CHECK(slurp(out + "/a.txt") == "second");
    CHECK_FALSE(fs::exists(out + "/sub/b.txt"));
    CHECK(hidden_entries(dir.path) == 0);

    // A file of the user's inside it: refused, untouched.
    put(out + "/notes.txt", "mine");
    auto refused = sb::OutputFolder::begin(out);
    REQUIRE_FALSE(refused);
    CHECK_THAT(refused.error().message(), Contains("notes.txt") && Contains("did not write"));
    CHECK(slurp(out + "/notes.txt") == "mine");
    CHECK(slurp(out + "/a.txt") == "second");

    // A folder suturebox never wrote (a home directory), and a file.
    fs::create_directories(dir.file("home/docs"));
    put(dir.file("home/docs/thesis.tex"), "years");
    auto home = sb::OutputFolder::begin(dir.file("home"));
    REQUIRE_FALSE(home);
    CHECK_THAT(home.error().message(), Contains("home") && Contains("thesis.tex") && Contains("no .suturebox-output manifest"));
    CHECK(slurp(dir.file("home/docs/thesis.tex")) == "years");
    put(dir.file("plain"), "data");
    auto file = sb::OutputFolder::begin(dir.file("plain"));
    REQUIRE_FALSE(file);
    CHECK_THAT(file.error().message(), Contains("not a folder"));
    CHECK(slurp(dir.file("plain")) == "data");

    // Abandoned (an error mid-way): what it built goes, nothing else.
    fs::create_directories(dir.file("empty"));
    {
        auto folder = sb::OutputFolder::begin(dir.file("empty"));
        REQUIRE(folder);
        put(folder->build_path() + "/half.txt", "cut");
    }
    CHECK(fs::is_directory(dir.file("empty")));
    CHECK(fs::is_empty(dir.file("empty")));
    CHECK(hidden_entries(dir.path) == 0);
}
