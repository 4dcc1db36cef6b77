#pragma once
// A derived sequence: a copy of a recorded sequence with new per-frame maps
// added (`suturebox label` adds label_left/right, `suturebox detect` adds
// det_left/right). The source is never modified: its calibration and every
// file its frames name are copied byte for byte (raw images stay raw), and
// the new maps are written in the same geometry as the stored images.
#include <string>

#include "suturebox/core/image.hpp"
#include "suturebox/core/load_error.hpp"
#include "suturebox/io/sequence.hpp"

namespace sb::app {

class DerivedSequence {
public:
    /// Creates `out_dir` (refusing the source folder itself). `keep_uv`:
    /// copy the UV images too (false drops their keys).
    static LoadResult<DerivedSequence> create(const SequenceReader& source, const std::string& out_dir, bool keep_uv);

    /// Copies frame `i`'s files; then set_map() may add maps to it.
    Result<void, LoadError> copy_frame(std::size_t i);
    /// Writes `img` (gray8) as <index>_<suffix>.pgm and sets `key`
    /// ("label_left", "det_right", ...) of frame `i` (already copied).
    Result<void, LoadError> set_map(std::size_t i, const std::string& key, const std::string& suffix, const ImageView& img);
    /// Writes sequence.yml.
    Result<void, LoadError> finish();

    const std::string& directory() const noexcept { return dir_; }

private:
    DerivedSequence() = default;
    const SequenceReader* source_ = nullptr;
    std::string dir_;
    bool keep_uv_ = true;
    SequenceDescription desc_;
};

} // namespace sb::app
