// HDF5 output files that are always released, whatever fails while writing.
//
// HDF5 1.10 cannot close a file whose final flush fails: H5Fclose frees the
// file but keeps its ID, and library termination at exit then walks the
// freed file (a crash in H5F__close_cb, or "infinite loop closing library").
// So outputs are written through a small POSIX file driver of our own: the
// first failed write (disk full, file size limit) is reported to HDF5 like
// any write error, so the writer stops and throws; from then on the file is
// known to be lost and every further write is discarded, so closing the
// objects and the file succeeds and HDF5 forgets the file.  The temporary
// file is removed by the caller's AtomicOutput.
//
// Include only from .cpp files that link HDF5 (filmcolor_hdf5).
#pragma once

#include <hdf5.h>

#include <cstdint>
#include <memory>
#include <string>

#include "common/io/hdf5_util.h"

namespace filmcolor {

// One HDF5 file being written.  Declare it before every other handle of the
// file (so it is destroyed after them); the destructor closes it without
// reporting (the error already in flight is the one that counts).
class Hdf5OutputFile {
 public:
  // Creates (truncates) `temp_path`; `where` names the output in messages.
  // InputError "WHERE: cannot create the file (REASON)" on failure.
  Hdf5OutputFile(const std::string& temp_path, std::string where);
  ~Hdf5OutputFile();
  Hdf5OutputFile(const Hdf5OutputFile&) = delete;
  Hdf5OutputFile& operator=(const Hdf5OutputFile&) = delete;

  hid_t get() const { return file_.get(); }
  // Flushes and closes the file; InputError "WHERE: cannot write the file
  // (REASON)" when any write, now or before, failed.  Every object of the
  // file must be closed by now.
  void Close();

 private:
  struct State;
  std::string where_;
  std::unique_ptr<State> state_;  // outlives the file: its driver reports there
  H5Id file_;
};

// Test hooks: make the N-th write to any output file (counted from the last
// reset) fail as a full disk does, to check that every writer gives up
// cleanly at every step.
namespace hdf5_write_faults {
// 0: no fault (the default).  Resets the count.
void FailWriteNumber(std::uint64_t n);
// Writes since the last FailWriteNumber.
std::uint64_t WritesSoFar();
}  // namespace hdf5_write_faults

}  // namespace filmcolor
