// The batch summary of `invert --images` (invert/batch.h), in the batch's
// output folder beside the frames' folders (columns and keys in
// docs/file-formats.md, "batch_summary.csv and batch_summary.json"):
//   DIR/batch_summary.csv   one row per frame, in list order
//   DIR/batch_summary.json  the same rows, the batch (table, schedule,
//                           times) and, with --shared-globals, the shared
//                           joint fit with its profiles and intervals
// Both are written before the first frame and rewritten after each, in
// list order, each atomically (common/core/atomic_file.h StagedOutputs);
// rows not yet run are "pending", and "complete" is true only in the last.
#pragma once

#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "invert/batch.h"

namespace filmcolor {

inline constexpr char kBatchSummaryCsv[] = "batch_summary.csv";
inline constexpr char kBatchSummaryJson[] = "batch_summary.json";
inline constexpr char kBatchSummaryFormat[] = "filmcolor-batch-summary";
// Version 2: rows may be pending ("status"), and the summary records its
// run id, its resume key, whether it is complete, and each row's run id
// and input stamp (version 1 was written once, at the end).
inline constexpr int kBatchSummaryVersion = 2;

// The CSV's text: a header line, then one line per frame (RFC 4180 quoting
// for fields with a comma, a quote or a line break; empty where a value does
// not apply).
std::string BatchSummaryCsv(const BatchResult& r);
nlohmann::json BatchSummaryJson(const BatchResult& r, const BatchOptions& o);
// Both files into `dir` (an existing folder), each atomically.
void WriteBatchSummary(const BatchResult& r, const BatchOptions& o, const std::string& dir);

// DIR/batch_summary.json (nullopt when there is none); InputError when it is
// not a summary of this format version.
std::optional<nlohmann::json> ReadBatchSummaryJson(const std::string& dir);
// A row of batch_summary.json as the FrameOutcome that wrote it (index and
// the list line are the caller's).
FrameOutcome FrameFromSummaryJson(const nlohmann::json& row);

}  // namespace filmcolor
