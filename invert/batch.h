// Many frames of one sample in one process (`invert --images LIST`, or
// several `--image`s).
//
// What is shared and what is per frame: the table is read once (LoadedTable,
// invert/invert_files.h) and so are the CIE tables; the search indices over
// slices of the table are built once and shared (SearchIndexCache,
// invert/inversion.h: free mode's kd-tree over the whole table, the fitted
// or fixed slices of the sweep and grain modes).  Per frame: the image and
// its height map, the masks, the global fits (unless shared) and, in paper
// mode's joint fit, the θm column regenerated at the frame's globals and its
// index (a few hundred nodes, built in well under a millisecond).
//
// Globals: fitted per frame as a single run fits them, or (shared_globals)
// fitted once by the joint fit (invert/joint_fit.h) over a sample drawn from
// every frame — each frame contributes the sample a single run of it draws
// (FitSamplePixels of its valid pixels, the same seed; all of them when it
// has fewer), so frames up to the rule's floor count equally and a larger
// frame in proportion to its sample — and the coarse
// step's sample is split between the frames (coarse_pixels / frames each, at
// least 16) so that its cost does not grow with the batch — and then every
// frame is inverted with them fixed (InversionOptions::given_globals).
// Identical colours of different frames are merged, their weights added; the
// weights stay counts of sampled pixels, so the profiles' paired standard
// errors (and the intervals) are those of the whole sample.
//
// Frames run `workers` at a time, each with threads / workers OpenMP threads
// (docs/invert.md "Many frames" gives the measurement behind the default).
// A frame that fails (unreadable image, every pixel masked, a height map of
// another size, ...) is reported with its one-line error and does not stop
// the others; its folder is removed when this batch created it.
//
// The batch folder describes its frames at every moment: the batch summary
// (invert/batch_io.h) is written before the first frame (every row pending)
// and rewritten, atomically and in list order, each time a frame finishes,
// so a batch stopped at any point (a time limit's SIGTERM, a SIGKILL) leaves
// its finished frames committed and described, the rest marked pending.
// Each frame's folder records its own run id (summary.json, result.h5,
// run.json), and so does its row.  `resume` finishes such a batch in the
// same folder: a frame is kept when its row says ok and its folder is still
// exactly the run the row names (run.json of that run id, every file's size
// and CRC-32 as listed), with the same input files (sizes and modification
// times) under the same command line (resume_key); every other frame runs
// again.  With shared globals the shared fit is run again over every frame
// (the sampling and the fit are deterministic for the same inputs), and a
// finished frame is kept only when its recorded globals are exactly the new
// fit's; docs/invert.md "Interrupted batches".
#pragma once

#include <cstddef>
#include <functional>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include "common/cli/cli_util.h"
#include "common/io/read_limits.h"
#include "invert/homogeneity.h"
#include "invert/inversion.h"
#include "invert/map_export.h"
#include "invert/result_io.h"

namespace filmcolor {

struct BatchFrame {
  std::string image, height;  // as opened (list entries resolved against the list file's folder); height may be empty
  int line = 0;               // 1-based line of the list file; 0: an --image of the command line
};

// The list file: one frame per line, `image[,height-map]`; leading and
// trailing blanks of each field are dropped, blank lines and lines whose
// first non-blank character is '#' are skipped, relative paths are taken
// relative to `base_dir` (the list file's folder; "" = as written).  A
// height-map field may be an HDF5 dataset, `file.h5:/dataset`.  Paths with
// a comma cannot be listed.  Throws InputError "NAME:LINE: ..." for a line
// with more than two fields or an empty field, and "NAME: ..." for a list
// without frames.
std::vector<BatchFrame> ParseImageList(std::istream& in, const std::string& name, const std::string& base_dir);
// The same from a file (InputError naming it when it cannot be read).
std::vector<BatchFrame> ReadImageList(const std::string& path);

// One output folder name per frame: the image's file stem ("tile_03" for
// ".../tile_03.png"); a stem already taken by an earlier frame of the list
// gets the first free "_2", "_3", ... suffix, so the names depend only on the
// list's order.  Names that would clash with the batch's own files
// (batch_summary.csv, batch_summary.json) or are empty are treated as taken
// ("frame" for an empty stem).
std::vector<std::string> FrameFolderNames(const std::vector<BatchFrame>& frames);

struct BatchOptions {
  InversionOptions inversion;  // every frame's (fixed globals apply to every frame)
  HeightMapOptions height_options;
  std::string table;           // the table file, read once
  std::string out_dir;         // an existing folder: one subfolder per frame, the batch summary
  QuickLooks quicklooks = QuickLooks::kBasic;
  MapExportOptions exports;
  std::string command_line;    // recorded in every frame's result.h5
  bool shared_globals = false; // one joint fit over every frame (paper mode, joint method)
  int workers = 0;             // frames at once; 0 = DefaultBatchWorkers
  FlagsByQuantity flags;       // how a frame's QuantityErrors are named (the front end's flags)
  ReadLimits limits;           // what one file read may hold (the table's, each frame's; InversionFiles)
  std::string run_id;          // this batch's (common/core/run_id.h); each frame gets its own
  bool resume = false;         // finish the batch already in out_dir (see above)
  // What must not differ between a batch and its resumption: a digest of
  // the command line without the options that do not change the outputs
  // (--resume, --threads, --frames-at-once, --quiet) and of the table file's
  // size and modification time.
  std::string resume_key;
};

// The default number of frames at once for `threads` OpenMP threads and
// `frames` frames: one frame per thread (measured on 2 cores: frames in
// parallel with one thread each beat frames one after another with both
// threads; docs/invert.md "Many frames").
int DefaultBatchWorkers(int threads, std::size_t frames);

// A global's interval from the joint fit's profile (joint_fit.h GlobalProfile).
struct GlobalInterval {
  double lo = 0, hi = 0;
  bool lo_open = false, hi_open = false;
  double standard_error = 0, resolution = 0;  // the joint fit's (NaN where not computed)
  double noise_bias_error = 0;                 // the noise-bias correction's error as an SD (0 without it)
};

struct FrameOutcome {
  std::size_t index = 0;  // in the list
  BatchFrame frame;
  std::string folder;     // under the batch's out_dir
  bool finished = false;  // false: pending (not yet run, or running)
  bool ok = false;
  bool resumed = false;   // kept from the interrupted batch (resume)
  std::string run_id;     // of the run that wrote the frame's folder (when ok)
  std::string input_stamp;  // the frame's files' sizes and modification times
  std::string error;      // one line, when failed
  // When ok: the mode's globals (unset where the mode has none, e.g. D0 and
  // α in free mode), their intervals (per-frame joint fit only), the
  // residuals and the pixel counts of the inverted region.
  std::string mode;
  std::optional<double> d0_nm, roughness, gain;
  std::optional<GlobalInterval> d0_interval, roughness_interval, gain_interval;
  std::size_t valid_pixels = 0, region_pixels = 0;
  double mean_delta_e00 = 0, median_delta_e00 = 0;
  double seconds = 0;  // wall time of the frame: reading, inverting, writing
};

// The shared globals' joint fit (shared_globals).
struct SharedGlobalsFit {
  JointFit fit;
  JointFitOptions options;    // as fitted (fixed globals, min_lightness filled in)
  std::size_t frames = 0;     // frames whose samples entered the fit
  std::size_t sampled_pixels = 0, coarse_pixels_per_frame = 0;
  double sampling_s = 0, fit_s = 0, homogeneity_s = 0;
};

struct BatchResult {
  std::vector<FrameOutcome> frames;  // in list order
  std::optional<SharedGlobalsFit> shared;  // shared_globals, when at least one frame could be sampled
  int workers = 1, threads_per_worker = 1;
  std::size_t search_indices_built = 0;
  // The frames' globals tested for one sample (homogeneity.h): their own
  // joint fits, or with --shared-globals each frame's globals near the
  // shared ones (FitJointGlobalsNear).
  std::optional<Homogeneity> homogeneity;
  double read_table_s = 0, total_s = 0;
  bool complete = false;  // every frame finished (the summary's last write)
  std::size_t resumed = 0;  // frames kept from the interrupted batch
  std::size_t failed() const;
};

// Progress, called after each frame (serialised; from the workers' threads).
struct BatchProgress {
  enum class Phase { kSampling, kInverting } phase = Phase::kInverting;
  std::size_t done = 0, total = 0;
  const FrameOutcome* frame = nullptr;  // the frame just finished (inverting), or failed while sampled
  double elapsed_s = 0;                 // since the phase began
};
using BatchObserver = std::function<void(const BatchProgress&)>;

// Inverts every frame into options.out_dir/<folder>/ (exactly a single run's
// outputs, WriteInversionOutputs), rewriting the batch summary
// (invert/batch_io.h) there before the first frame and after each.  Throws
// InputError when the batch itself cannot run (the table or the CIE data
// unreadable, no frames, options that do not go with shared globals, a
// resume of a folder that holds no batch of this command line); these are
// found before the first summary is written, so nothing is.  A later failure
// of the batch as a whole (the shared fit) leaves the summary with its rows
// pending.  The test hook KillPoint("batch_frame_done") is passed
// after each frame's summary is written.
BatchResult InvertBatch(const std::vector<BatchFrame>& frames, const BatchOptions& options,
                        const BatchObserver& on_progress = {});

// A frame's files' sizes and modification times ("BYTES@SECONDS.NANOSECONDS"
// for the image, then the height map's file), as FrameOutcome::input_stamp;
// "missing" for a file that cannot be read (such a frame fails anyway).
std::string FileStamp(const std::string& path);
std::string FrameInputStamp(const BatchFrame& frame);

// A front end's progress on `err` (as every program reports progress):
// on a terminal one line redrawn in place after each frame — frames done /
// total, frames/s, time elapsed, ETA — with failed frames as lines above it;
// elsewhere one plain line per frame; nothing when `quiet`.
BatchObserver BatchProgressPrinter(std::ostream& err, bool terminal, bool quiet);

}  // namespace filmcolor
