// Fault injection for the HDF5 writers: a writer is run failing at each of its
// HDF5 writes in turn (common/io/hdf5_output_file.h), as a full disk would
// fail it, and must give up cleanly every time.
#pragma once

#include <gtest/gtest.h>
#include <hdf5.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>
#include <vector>

#include "common/core/errors.h"
#include "common/io/hdf5_output_file.h"

namespace filmcolor {

inline std::string FileBytesOf(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

inline std::vector<std::string> FolderNames(const std::filesystem::path& folder) {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(folder)) names.push_back(entry.path().filename().string());
  return names;
}

// Runs `write` (which writes `final_path`, in a folder of its own) once
// unfaulted, then failing at its 1st, 2nd, ... HDF5 write up to its last.
// Each faulted run must throw one InputError line that says why, leave the
// first run's file byte for byte and nothing else in the folder, and leave
// no HDF5 object open (a file HDF5 could not let go of crashes the process
// at exit).  Returns the writes of the unfaulted run.
inline std::uint64_t ExpectEveryWriteFaultRefused(const std::string& final_path, const std::function<void()>& write,
                                                  std::uint64_t max_writes = 400) {
  const std::filesystem::path folder = std::filesystem::path(final_path).parent_path();
  hdf5_write_faults::FailWriteNumber(0);
  write();
  const std::uint64_t writes = hdf5_write_faults::WritesSoFar();
  const std::string good = FileBytesOf(final_path);
  const std::vector<std::string> good_names = FolderNames(folder);
  EXPECT_GT(writes, 0u);
  EXPECT_LE(writes, max_writes) << "keep the output small, so that the test stays quick";
  for (std::uint64_t n = 1; n <= writes && n <= max_writes; ++n) {
    SCOPED_TRACE("failing HDF5 write " + std::to_string(n) + " of " + std::to_string(writes));
    hdf5_write_faults::FailWriteNumber(n);
    std::string message;
    try {
      write();
      ADD_FAILURE() << "the write succeeded although write " << n << " failed";
    } catch (const InputError& e) {
      message = e.what();
    }
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_NE(message.find("No space left on device"), std::string::npos) << message;
    EXPECT_EQ(H5Fget_obj_count(H5F_OBJ_ALL, H5F_OBJ_ALL), 0) << "an HDF5 object was left open";
    EXPECT_EQ(FolderNames(folder), good_names) << "a temporary file was left, or the output removed";
    EXPECT_TRUE(FileBytesOf(final_path) == good) << "the earlier good output changed";
  }
  hdf5_write_faults::FailWriteNumber(0);
  return writes;
}

}  // namespace filmcolor
