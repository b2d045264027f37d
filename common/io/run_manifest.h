// A run folder's commit record, FOLDER/run.json, written last:
//
//   {"format": "filmcolor-run-manifest", "format_version": 1,
//    "run_id": "...", "program": "invert",
//    "files": [{"name": "summary.json", "bytes": 1234, "crc32": "9a3c..."}, ...]}
//
// A run withdraws the folder's earlier manifest before it moves its first
// file into place and writes its own after the last (common/core/atomic_file.h
// StagedOutputs), so a folder with a manifest holds exactly the files it lists,
// of its run, with the sizes and CRC-32s it gives; a folder without one is a
// run that did not finish its commit (or predates manifests: then none of its
// files records a run id either).  POSIX cannot rename several files at once
// (rename() cannot replace a non-empty folder, renameat2's RENAME_EXCHANGE is
// Linux-only and missing on NFS and many cluster file systems), so this record
// is what makes the commit one unit for a reader on every file system.
//
// CRC-32 (zlib's, the polynomial of PNG and gzip) detects a file replaced or
// damaged by accident; it is no defence against deliberate forgery.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace filmcolor {

inline constexpr char kRunManifestName[] = "run.json";
inline constexpr char kRunManifestFormat[] = "filmcolor-run-manifest";
inline constexpr int kRunManifestVersion = 1;

struct RunManifest {
  struct File {
    std::string name;  // in the folder
    std::uint64_t bytes = 0;
    std::string crc32;  // 8 lower-case hexadecimal digits
  };
  std::string run_id, program;
  std::vector<File> files;
};

// CRC-32 of a file's bytes, as 8 hexadecimal digits (InputError naming
// `where` when it cannot be read).
std::string FileCrc32Hex(const std::string& path, const std::string& where);

// Removes FOLDER/run.json (and flushes the folder), before a commit.
void WithdrawRunManifest(const std::string& folder);

// Writes FOLDER/run.json for `files` (paths in FOLDER, as committed),
// atomically and flushed to disk.
void WriteRunManifest(const std::string& folder, const std::string& run_id, const std::string& program,
                      const std::vector<std::string>& files);

// FOLDER/run.json, or nullopt when there is none; InputError when it is not a
// manifest of this format.
std::optional<RunManifest> ReadRunManifest(const std::string& folder);

// "" when FOLDER has a manifest of run `run_id` (any run when empty) whose
// every file is there with its size and CRC-32, else what disagrees, in a
// few words ("no run.json", "result.h5: 1200 bytes, run.json says 1300").
std::string RunFolderDisagreement(const std::string& folder, const std::string& run_id = "");

}  // namespace filmcolor
