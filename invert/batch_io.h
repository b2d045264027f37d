// The batch summary of `invert --images` (invert/batch.h), in the batch's
// output folder beside the frames' folders (columns and keys in
// docs/file-formats.md, "batch_summary.csv and batch_summary.json"):
//   DIR/batch_summary.csv   one row per frame, in list order
//   DIR/batch_summary.json  the same rows, the batch (table, schedule,
//                           times) and, with --shared-globals, the shared
//                           joint fit with its profiles and intervals
// Both are staged and moved into place together (common/core/atomic_file.h
// StagedOutputs), after every frame.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

#include "invert/batch.h"

namespace filmcolor {

inline constexpr char kBatchSummaryCsv[] = "batch_summary.csv";
inline constexpr char kBatchSummaryJson[] = "batch_summary.json";
inline constexpr char kBatchSummaryFormat[] = "filmcolor-batch-summary";
inline constexpr int kBatchSummaryVersion = 1;

// The CSV's text: a header line, then one line per frame (RFC 4180 quoting
// for fields with a comma, a quote or a line break; empty where a value does
// not apply).
std::string BatchSummaryCsv(const BatchResult& r);
nlohmann::json BatchSummaryJson(const BatchResult& r, const BatchOptions& o);
// Both files into `dir` (an existing folder).
void WriteBatchSummary(const BatchResult& r, const BatchOptions& o, const std::string& dir);

}  // namespace filmcolor
