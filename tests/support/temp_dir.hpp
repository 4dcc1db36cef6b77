#pragma once
// TempDir: a fresh, uniquely named directory under the system temp dir for
// one test, removed with everything in it when the test ends.
#include <atomic>
#include <filesystem>
#include <string>
#include <system_error>

#include <unistd.h>

namespace sb::test {

struct TempDir {
    std::filesystem::path path;

    explicit TempDir(const std::string& tag = "sb-test") {
        static std::atomic<int> counter{0};
        path = std::filesystem::temp_directory_path() /
               (tag + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
        std::filesystem::remove_all(path);
        std::filesystem::create_directories(path);
    }
    ~TempDir() {
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;

    /// Path of `name` inside the directory.
    std::string file(const std::string& name) const { return (path / name).string(); }
};

} // namespace sb::test
