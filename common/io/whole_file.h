// Reading an input file whole, within a byte budget: a regular file's size
// is checked before anything is read; a pipe or a device (whose size is
// unknown) is read up to the budget and one byte more, so that reading
// `/dev/zero` or an endless pipe stops there with a refusal.
#pragma once

#include <cstdint>
#include <string>

#include "common/io/read_limits.h"

namespace filmcolor {

// The bytes of `path`.  `what` names the file in messages ("the camera
// profile"): "PATH: WHAT holds N bytes (..), above the memory limit ..".
// Whether the path exists and is a file is the caller's to check first
// (InputFileProblem); a file that cannot be opened or read is an InputError.
std::string ReadWholeFile(const std::string& path, const std::string& what, const ReadLimits& limits);

// The same with a fixed size limit of the format (a camera profile, a
// colour-chart reference), named `limit_name` in messages.
std::string ReadWholeFile(const std::string& path, const std::string& what, std::uint64_t max_bytes,
                          const std::string& limit_name);

}  // namespace filmcolor
