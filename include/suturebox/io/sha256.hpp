#pragma once
// SHA-256 (FIPS 180-4), for the detector model's integrity check: the
// sidecar carries its ONNX file's digest and a mismatch is refused at
// start-up (an ONNX with 8 bytes of its weights changed loaded and found
// 191,017 thread pixels where the good model finds 302). Start-up code only.
#include <string>
#include <string_view>

namespace sb {

/// The digest of `bytes` as 64 lower-case hex digits (what sha256sum prints).
std::string sha256_hex(std::string_view bytes);

} // namespace sb
