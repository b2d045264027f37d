// What is wrong with a path given as an input file, worded for the one-line
// refusals of every reader (tables, images, height maps, truth files,
// material files).
#pragma once

#include <string>

namespace filmcolor {

// Why `path` cannot be read as an input file, worded to follow the path in a
// message: "does not exist", "is a symbolic link to a missing file", "is a
// loop of symbolic links", "is a folder, not a file", "cannot be reached
// (permission denied)", or "cannot be examined (REASON)"; empty when it names
// a file (whether its content is sound is the reader's business).
std::string InputFileProblem(const std::string& path);

}  // namespace filmcolor
