#include "invert/batch.h"

#include <omp.h>
#include <sys/stat.h>

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <iomanip>
#include <map>
#include <memory>
#include <mutex>
#include <ostream>
#include <set>
#include <sstream>
#include <thread>

#include "common/colour/cie_data.h"
#include "common/core/errors.h"
#include "common/core/kill_point.h"
#include "common/core/run_id.h"
#include "common/core/run_lock.h"
#include "common/core/text.h"
#include "common/core/timing.h"
#include "common/io/cie_files.h"
#include "common/io/image_io.h"
#include "common/io/run_manifest.h"
#include "common/io/whole_file.h"
#include "invert/batch_io.h"
#include "invert/invert_files.h"
#include "invert/refine.h"

namespace filmcolor {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// The coarse step's sample per frame never drops below this many pixels.
constexpr std::size_t kMinCoarsePixelsPerFrame = 16;

// One-line message of an exception (a frame's error).
std::string OneLine(const std::string& message) {
  std::string s = message;
  std::replace(s.begin(), s.end(), '\n', ' ');
  std::replace(s.begin(), s.end(), '\r', ' ');
  return s;
}

// The per-frame samples merged: identical colours (of different frames) are
// one entry with the weights added, in order of first appearance; each
// frame's tiles stay its own (numbered after the previous frames').
FitSample MergeFitSamples(const std::vector<const FitSample*>& samples) {
  FitSample merged;
  std::map<std::array<double, 3>, std::size_t> index;
  for (const FitSample* s : samples) {
    std::vector<std::uint32_t> slot(s->xyz_image.size());
    for (std::size_t i = 0; i < s->xyz_image.size(); ++i) {
      const Vec3& x = s->xyz_image[i];
      const auto [it, inserted] = index.emplace(std::array<double, 3>{x[0], x[1], x[2]}, merged.xyz_image.size());
      if (inserted) {
        merged.xyz_image.push_back(x);
        merged.weight.push_back(s->weight[i]);
        if (i < s->codes.size()) merged.codes.push_back(s->codes[i]);
        if (i < s->corrections.size()) merged.corrections.push_back(s->corrections[i]);
      } else {
        merged.weight[it->second] += s->weight[i];
      }
      slot[i] = static_cast<std::uint32_t>(it->second);
    }
    for (const FitSample::TileCount& t : s->tiles)
      merged.tiles.push_back({slot[t.colour], merged.tile_count + t.tile, t.count});
    merged.tile_count += s->tile_count;
  }
  // Codes only where every frame had them, at one full scale.
  bool one_scale = !samples.empty();
  for (const FitSample* s : samples) one_scale = one_scale && s->max_code == samples.front()->max_code && s->max_code > 0;
  if (one_scale && merged.codes.size() == merged.xyz_image.size()) {
    merged.max_code = samples.front()->max_code;
  } else {
    merged.codes.clear();
  }
  if (merged.corrections.size() != merged.xyz_image.size()) merged.corrections.clear();
  return merged;
}

std::optional<GlobalInterval> IntervalOf(const JointFit& fit, const std::string& parameter) {
  for (const GlobalProfile& p : fit.profiles)
    if (p.parameter == parameter)
      return GlobalInterval{p.lo, p.hi, p.lo_open, p.hi_open, p.standard_error, p.resolution, p.noise_bias_error};
  return std::nullopt;
}

// One batch: the shared inputs, the schedule, the frames' outcomes.
class BatchRun {
 public:
  BatchRun(const std::vector<BatchFrame>& frames, const BatchOptions& o, const BatchObserver& observer)
      : frames_(frames), o_(o), observer_(observer), folders_(FrameFolderNames(frames)) {}

  BatchResult Run() {
    const auto start = Clock::now();
    if (frames_.empty()) throw InputError("no frames to invert; expected at least one image");
    CheckOptions();
    Schedule();
    result_.frames.resize(frames_.size());
    for (std::size_t i = 0; i < frames_.size(); ++i) {
      result_.frames[i].index = i;
      result_.frames[i].frame = frames_[i];
      result_.frames[i].folder = folders_[i];
      result_.frames[i].input_stamp = FrameInputStamp(frames_[i]);
    }
    if (o_.resume) ReadEarlierFrames();  // before any work: a resume that cannot be is refused at once
    const auto t0 = Clock::now();
    table_ = std::make_unique<LoadedTable>(o_.table, LoadedTable::NoXyz(), o_.limits);
    cie_ = LoadCieData();
    result_.read_table_s = SecondsSince(t0);
    frame_options_ = o_.inversion;
    recorded_options_ = o_.inversion;
    std::vector<std::size_t> todo(frames_.size());
    for (std::size_t i = 0; i < todo.size(); ++i) todo[i] = i;
    if (!o_.shared_globals) todo = KeepFinishedFrames(todo);
    WriteBatchSummary(result_, o_, o_.out_dir);  // every row pending (or kept): described from the start
    if (o_.shared_globals) {
      todo = KeepFinishedFrames(FitSharedGlobals(todo));
      WriteSummaryNow();
    }
    InvertFrames(todo);
    if (!o_.shared_globals) TestFramesForOneSample();
    result_.search_indices_built = indices_.size();
    result_.total_s = SecondsSince(start);
    result_.complete = true;
    WriteBatchSummary(result_, o_, o_.out_dir);
    return std::move(result_);
  }

 private:
  void CheckOptions() const {
    const InversionOptions& io = o_.inversion;
    if (!o_.shared_globals) return;
    if (io.mode != InversionMode::kPaper || io.d0_method != InversionOptions::D0Method::kJoint)
      throw InputError("--shared-globals: needs the paper mode and --d0-method joint (the globals of one joint fit)");
    if (io.fit_film_index)
      throw InputError("--shared-globals: not with --fit film-index (the index would be a fourth shared global)");
    if (io.d0_nm && io.roughness && io.gain)
      throw InputError("--shared-globals: D0, alpha and the gain are all fixed; there is nothing to fit");
  }

  // Frames at once and threads each: all threads to one frame when there is
  // one, else `workers` frames (DefaultBatchWorkers) with the threads split.
  void Schedule() {
    const int threads = std::max(1, omp_get_max_threads());
    int workers = o_.workers > 0 ? o_.workers : DefaultBatchWorkers(threads, frames_.size());
    workers = std::max(1, std::min<int>(workers, static_cast<int>(frames_.size())));
    result_.workers = workers;
    result_.threads_per_worker = std::max(1, threads / workers);
  }

  InversionFiles FilesOf(std::size_t i) const {
    InversionFiles f;
    f.image = frames_[i].image;
    f.height = frames_[i].height;
    f.height_options = o_.height_options;
    f.table = o_.table;
    f.limits = o_.limits;
    return f;
  }

  // Runs work(i) for every i of `todo`, result_.workers at a time (fewer
  // when there are fewer frames), each with its share of the threads; the
  // observer is told after each.  `work` must not throw.
  void ForEachFrame(const std::vector<std::size_t>& todo, BatchProgress::Phase phase,
                    const std::function<void(std::size_t)>& work) {
    if (todo.empty()) return;
    const int threads = std::max(1, omp_get_max_threads());
    const int workers = std::max(1, std::min<int>(result_.workers, static_cast<int>(todo.size())));
    const int per_worker = std::max(1, threads / workers);
    const auto start = Clock::now();
    std::atomic<std::size_t> next{0};
    std::size_t done = 0;
    std::mutex progress_mutex;
    const auto loop = [&] {
      for (std::size_t k = next++; k < todo.size(); k = next++) {
        work(todo[k]);
        const std::lock_guard<std::mutex> lock(progress_mutex);
        ++done;
        if (observer_)
          observer_(BatchProgress{phase, done, todo.size(), &result_.frames[todo[k]], SecondsSince(start)});
      }
    };
    if (workers == 1) {
      loop();  // on this thread, with all of its threads
      return;
    }
    std::vector<std::thread> pool;
    for (int w = 0; w < workers; ++w)
      pool.emplace_back([&] {
        omp_set_num_threads(per_worker);  // a new thread starts from OpenMP's defaults
        loop();
      });
    for (std::thread& t : pool) t.join();
  }

  // --shared-globals: every frame's fit samples, one joint fit over them;
  // the frames that could be sampled are returned (the others failed).
  std::vector<std::size_t> FitSharedGlobals(const std::vector<std::size_t>& todo) {
    SharedGlobalsFit& shared = shared_.emplace();
    JointFitOptions& jo = shared.options;
    jo = o_.inversion.joint;
    jo.d0_nm = o_.inversion.d0_nm;
    jo.roughness = o_.inversion.roughness;
    jo.gain = o_.inversion.gain;
    jo.fit_film_index = false;
    shared.coarse_pixels_per_frame = std::max(
        kMinCoarsePixelsPerFrame, (jo.coarse_pixels + todo.size() - 1) / std::max<std::size_t>(1, todo.size()));
    std::vector<std::optional<JointFitSamples>> samples(frames_.size());
    auto t0 = Clock::now();
    ForEachFrame(todo, BatchProgress::Phase::kSampling, [&](std::size_t i) {
      FrameOutcome& f = result_.frames[i];
      const auto frame_start = Clock::now();
      try {
        const ImageFiles images = ReadImageFiles(FilesOf(i));
        const InversionInputs in{images.image, *table_, cie_, images.heights ? &*images.heights : nullptr, nullptr};
        samples[i] = WithFlagNames(o_.flags, [&] {
          return DrawJointFitSamples(in, o_.inversion, shared.coarse_pixels_per_frame);
        });
        f.ok = true;
      } catch (const std::exception& e) {
        Fail(f, e);
      }
      f.seconds = SecondsSince(frame_start);  // the inversion adds its own
    });
    shared.sampling_s = SecondsSince(t0);
    std::vector<std::size_t> sampled;
    std::vector<const FitSample*> fine, coarse;
    std::size_t clipped = 0;
    // The noise of the merged sample: per channel the RMS of the frames'
    // estimates, weighted by their sampled pixels (frames of one sample
    // and one camera: alike).
    std::array<double, 3> noise_sq{0.0, 0.0, 0.0};
    double noise_weight = 0;
    bool noise_known = true;
    for (std::size_t i : todo)
      if (samples[i]) {
        sampled.push_back(i);
        fine.push_back(&samples[i]->sample);
        coarse.push_back(&samples[i]->coarse);
        clipped += samples[i]->clipped_pixels_left_out;
        double frame_pixels = 0;
        for (double w : samples[i]->sample.weight) {
          shared.sampled_pixels += static_cast<std::size_t>(w);
          frame_pixels += w;
        }
        noise_known = noise_known && samples[i]->noise.estimated();
        for (std::size_t c = 0; c < 3; ++c)
          noise_sq[c] += frame_pixels * samples[i]->noise.sigma_dn[c] * samples[i]->noise.sigma_dn[c];
        noise_weight += frame_pixels;
        jo.min_lightness = samples[i]->min_lightness;
      }
    if (sampled.empty()) {
      shared_.reset();
      return sampled;
    }
    shared.frames = sampled.size();
    if (noise_known && noise_weight > 0)
      for (std::size_t c = 0; c < 3; ++c) jo.noise_sigma_dn[c] = std::sqrt(noise_sq[c] / noise_weight);
    t0 = Clock::now();
    const Table& table = table_->table();
    const FacetFilmModel model = ModelFromTable(table, cie_);
    shared.fit = FitJointGlobals(table, model, cie_, MergeFitSamples(fine), MergeFitSamples(coarse), jo);
    shared.fit.clipped_pixels_left_out = clipped;
    shared.fit_s = SecondsSince(t0);
    // Are the frames one sample, as the shared fit assumes?  Each frame's
    // own globals near the shared ones (FitJointGlobalsNear), tested.
    t0 = Clock::now();
    if (!jo.fit_white_balance && !jo.fit_film_index) {
      const std::vector<std::string> names = {"d0_nm", "roughness", "gain"};
      std::vector<std::vector<GlobalEstimate>> estimates(names.size());
      for (std::size_t i : sampled) {
        // Without the noise-bias correction: frames of one sample and one
        // camera share their noise bias, which the test's differences
        // cancel, and the correction is most of such a fit's cost.
        JointFitOptions frame_options = jo;
        frame_options.noise_bias_correction = false;
        frame_options.noise_bias_widen = false;
        const JointFit own = FitJointGlobalsNear(table, model, cie_, samples[i]->sample, shared.fit, frame_options);
        for (std::size_t g = 0; g < names.size(); ++g)
          for (const GlobalProfile& p : own.profiles)
            if (p.parameter == names[g]) estimates[g].push_back({p.best, p.standard_error, p.resolution});
      }
      const Homogeneity h = TestHomogeneity(names, estimates);
      if (!h.tests.empty()) result_.homogeneity = h;
    }
    shared.homogeneity_s = SecondsSince(t0);
    // Every frame then runs with the fit's globals fixed, and its files say
    // so as if --d0 --roughness --gain had been given.
    frame_options_.d0_nm.reset();
    frame_options_.roughness.reset();
    frame_options_.gain.reset();
    frame_options_.given_globals = InversionOptions::GivenGlobals{shared.fit.d0_nm, shared.fit.roughness,
                                                                  shared.fit.gain};
    recorded_options_.d0_nm = shared.fit.d0_nm;
    recorded_options_.roughness = shared.fit.roughness;
    recorded_options_.gain = shared.fit.gain;
    result_.shared = shared_;
    return sampled;
  }

  static void Fail(FrameOutcome& f, const std::exception& e) {
    f.finished = true;
    f.ok = false;
    f.error = dynamic_cast<const InputError*>(&e) ? OneLine(e.what()) : "internal error: " + OneLine(e.what());
  }

  // The frames' own joint-fit globals (those with intervals) tested for
  // one sample (homogeneity.h); nothing with fewer than two such frames.
  void TestFramesForOneSample() {
    const std::vector<std::string> names = {"d0_nm", "roughness", "gain"};
    std::vector<std::vector<GlobalEstimate>> estimates(names.size());
    for (const FrameOutcome& f : result_.frames) {
      if (!f.ok) continue;
      const std::optional<double> values[] = {f.d0_nm, f.roughness, f.gain};
      const std::optional<GlobalInterval>* intervals[] = {&f.d0_interval, &f.roughness_interval, &f.gain_interval};
      for (std::size_t g = 0; g < names.size(); ++g)
        if (values[g] && *intervals[g])
          estimates[g].push_back({*values[g], (*intervals[g])->standard_error, (*intervals[g])->resolution,
                                  (*intervals[g])->noise_bias_error});
    }
    const Homogeneity h = TestHomogeneity(names, estimates);
    if (!h.tests.empty()) result_.homogeneity = h;
  }

  void InvertFrames(const std::vector<std::size_t>& todo) {
    ForEachFrame(todo, BatchProgress::Phase::kInverting, [&](std::size_t i) { InvertFrame(i); });
  }

  // The batch summary as it stands (under summary_mutex_ once frames run in
  // parallel).  A failure is kept for the end: the batch goes on, and the
  // summary on disk is the previous one, which marks this frame pending.
  void WriteSummaryNow() {
    try {
      WriteBatchSummary(result_, o_, o_.out_dir);
    } catch (const std::exception& e) {
      if (summary_error_.empty()) summary_error_ = e.what();
    }
  }

  // One frame into out_dir/<folder>: exactly a single run's outputs.  A
  // folder this batch created is removed again when the frame fails (every
  // output is staged, so it is empty); an existing one keeps what it held.
  // The frame's row is filled in a copy and published with the summary.
  void InvertFrame(std::size_t index) {
    FrameOutcome f = result_.frames[index];
    const auto start = Clock::now();
    const fs::path dir = fs::path(o_.out_dir) / f.folder;
    bool created = false;
    try {
      std::error_code ec;
      const fs::file_status status = fs::status(dir, ec);
      if (fs::exists(status) && !fs::is_directory(status))
        throw InputError("'" + dir.string() + "' exists and is not a folder; expected the frame's output folder");
      if (!fs::exists(status)) {
        created = fs::create_directory(dir, ec);
        // false without an error: another process made it in between (its
        // run lock, below, then decides).
        if (ec || !fs::is_directory(dir))
          throw InputError("cannot create the folder '" + dir.string() + "'" + (ec ? ": " + ec.message() : ""));
      }
      const std::string run_id = NewRunId();
      {
        // The frame's folder is held as a single run holds its --out: a run
        // of `invert --out` into it meanwhile is refused, and a live one
        // there fails this frame instead of mixing their files.
        const RunLock lock(dir.string(), "frame folder", run_id);
        const InversionFiles files = FilesOf(f.index);
        InversionResult r = WithFlagNames(o_.flags, [&] {
          return InvertFiles(files, *table_, cie_, frame_options_, {}, &indices_);
        });
        WriteInversionOutputs(r, recorded_options_, files, o_.command_line, dir.string(), o_.quicklooks, {},
                              o_.exports, run_id);
        Record(f, r);
      }
      f.run_id = run_id;
      f.ok = true;
      f.finished = true;
    } catch (const std::exception& e) {
      Fail(f, e);
      std::error_code ec;
      if (created) fs::remove(dir, ec);
    }
    f.seconds += SecondsSince(start);
    {
      const std::lock_guard<std::mutex> lock(summary_mutex_);
      result_.frames[index] = std::move(f);
      WriteSummaryNow();
    }
    KillPoint("batch_frame_done");
  }

  // --resume: the rows of the interrupted batch in out_dir, by list position.
  void ReadEarlierFrames() {
    const std::optional<nlohmann::json> j = ReadBatchSummaryJson(o_.out_dir);
    if (!j)
      throw InputError("--resume: '" + o_.out_dir + "' holds no " + kBatchSummaryJson +
                       "; there is no batch to resume (run without --resume)");
    if (j->value("resume_key", "") != o_.resume_key)
      throw InputError("--resume: the batch in '" + o_.out_dir + "' was run with another command line or table (" +
                       PrintableText(j->value("command_line", "?")) +
                       "); resume it with the same options (--threads, --frames-at-once and --quiet may differ), "
                       "or run without --resume to start again");
    const nlohmann::json& rows = (*j)["frames"];
    if (rows.size() != frames_.size())
      throw InputError("--resume: the list has " + std::to_string(frames_.size()) + " frames, the batch in '" +
                       o_.out_dir + "' " + std::to_string(rows.size()) +
                       "; resume with the same list, or run without --resume");
    earlier_.resize(frames_.size());
    for (std::size_t i = 0; i < rows.size(); ++i) earlier_[i] = FrameFromSummaryJson(rows[i]);
  }

  // Whether the interrupted batch's row `e` of frame i still describes the
  // frame's folder and inputs, so the frame need not run again.
  bool Keepable(const FrameOutcome& e, std::size_t i) const {
    const FrameOutcome& now = result_.frames[i];
    if (!e.finished || !e.ok || e.run_id.empty() || e.folder != now.folder || e.frame.image != now.frame.image ||
        e.frame.height != now.frame.height || e.input_stamp != now.input_stamp)
      return false;
    if (shared_) {  // the globals it ran with must be exactly the refit's
      const JointFit& s = shared_->fit;
      if (e.d0_nm != s.d0_nm || e.roughness != s.roughness || e.gain != s.gain) return false;
    }
    return RunFolderDisagreement((fs::path(o_.out_dir) / now.folder).string(), e.run_id).empty();
  }

  // The frames of `todo` still to run; the others are kept from the
  // interrupted batch (resume).
  std::vector<std::size_t> KeepFinishedFrames(const std::vector<std::size_t>& todo) {
    if (earlier_.empty()) return todo;
    std::vector<std::size_t> rest;
    for (std::size_t i : todo) {
      if (!Keepable(earlier_[i], i)) {
        rest.push_back(i);
        continue;
      }
      FrameOutcome kept = earlier_[i];
      kept.index = i;
      kept.frame = frames_[i];
      kept.resumed = true;
      result_.frames[i] = std::move(kept);
      ++result_.resumed;
    }
    return rest;
  }

  // The row of a frame that succeeded (the globals as summary.json gives them).
  void Record(FrameOutcome& f, const InversionResult& r) const {
    const InversionOptions& o = recorded_options_;
    f.mode = r.mode_name;
    if (r.d0_sweep || o.d0_nm || r.joint_fit) f.d0_nm = r.d0_fit_nm;
    if (r.roughness_gain || o.roughness || r.joint_fit) f.roughness = r.roughness_fit;
    f.gain = r.gain_fit;
    if (r.joint_fit && !o_.shared_globals) {
      f.d0_interval = IntervalOf(*r.joint_fit, "d0_nm");
      f.roughness_interval = IntervalOf(*r.joint_fit, "roughness");
      f.gain_interval = IntervalOf(*r.joint_fit, "gain");
    }
    f.valid_pixels = r.valid_pixels;
    f.region_pixels = static_cast<std::size_t>(r.width) * static_cast<std::size_t>(r.height);
    f.mean_delta_e00 = r.mean_delta_e00;
    f.median_delta_e00 = r.median_delta_e00;
  }

  const std::vector<BatchFrame>& frames_;
  const BatchOptions& o_;
  const BatchObserver& observer_;
  const std::vector<std::string> folders_;
  std::unique_ptr<LoadedTable> table_;
  CieData cie_;
  SearchIndexCache indices_;
  InversionOptions frame_options_;     // what every frame runs with
  InversionOptions recorded_options_;  // what its files record (the shared globals as fixed ones)
  std::optional<SharedGlobalsFit> shared_;
  BatchResult result_;
  std::vector<FrameOutcome> earlier_;  // resume: the interrupted batch's rows (empty otherwise)
  std::mutex summary_mutex_;
  std::string summary_error_;          // the first failed rewrite of the summary (the last one throws)
};

}  // namespace

namespace {

constexpr char kUtf8Bom[] = "\xef\xbb\xbf";

// Refuses a list that is UTF-16 text (by its byte-order mark, or by NUL
// bytes in most of its lines, as UTF-16 puts one beside every ASCII letter).
void RequireUtf8List(const std::string& text, const std::string& name) {
  const std::string refusal = name + ": the list is UTF-16 text (";
  const std::string expected = "); expected the list as UTF-8 text, one image[,height-map] per line";
  if (text.rfind("\xff\xfe", 0) == 0) throw InputError(refusal + "byte-order mark FF FE" + expected);
  if (text.rfind("\xfe\xff", 0) == 0) throw InputError(refusal + "byte-order mark FE FF" + expected);
  std::size_t lines = 0, with_nul = 0;
  for (const std::string& line : SplitLines(text)) {
    if (line.empty()) continue;
    ++lines;
    with_nul += line.find('\0') != std::string::npos;
  }
  if (lines > 0 && 2 * with_nul > lines)
    throw InputError(refusal + "NUL bytes in " + std::to_string(with_nul) + " of its " + std::to_string(lines) +
                     " lines" + expected);
}

// Refuses a line holding a NUL or another control character (a tab is a
// blank; C1 controls too, which terminals obey) or bytes that are not UTF-8.
void RequirePrintableLine(const std::string& line, const std::string& where) {
  for (std::size_t i = 0; i < line.size();) {
    char32_t cp = 0;
    const std::size_t n = Utf8SequenceAt(line, i, &cp);
    if (n == 0)
      throw InputError(where + "the line is not UTF-8 text (the byte " + PrintableText(line.substr(i, 1)) +
                       " at byte " + std::to_string(i + 1) + ") in '" + PrintableText(line) +
                       "'; expected the list as UTF-8 text, one image[,height-map] per line");
    if ((cp < 0x20 && cp != '\t') || (cp >= 0x7f && cp < 0xa0))
      throw InputError(where + "the line holds the control character " + PrintableText(line.substr(i, n)) + " in '" +
                       PrintableText(line) + "'; expected printable text");
    i += n;
  }
}

}  // namespace

std::vector<BatchFrame> ParseImageList(std::istream& in, const std::string& name, const std::string& base_dir) {
  std::vector<BatchFrame> frames;
  const auto resolve = [&](const std::string& p) {
    if (base_dir.empty() || fs::path(p).is_absolute()) return p;
    return (fs::path(base_dir) / p).string();
  };
  std::string all((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  RequireUtf8List(all, name);
  if (all.rfind(kUtf8Bom, 0) == 0) all.erase(0, 3);
  const std::vector<std::string> lines = SplitLines(all);
  for (std::size_t index = 0; index < lines.size(); ++index) {
    const int number = static_cast<int>(index) + 1;
    const std::string where = name + ":" + std::to_string(number) + ": ";
    RequirePrintableLine(lines[index], where);
    const std::string text = Trim(lines[index]);
    if (text.empty() || text[0] == '#') continue;
    const std::vector<std::string> fields = SplitOn(text, ',');
    if (fields.size() > 2)
      throw InputError(where + "expected image[,height-map], found " + std::to_string(fields.size()) +
                       " comma-separated fields in '" + text + "'");
    BatchFrame f;
    f.line = number;
    const std::string image = Trim(fields[0]);
    if (image.empty())
      throw InputError(where + "the image field is empty in '" + text + "'; expected image[,height-map]");
    f.image = resolve(image);
    if (fields.size() == 2) {
      const std::string height = Trim(fields[1]);
      if (height.empty())
        throw InputError(where + "the height-map field after the comma is empty in '" + text +
                         "'; expected image[,height-map]");
      f.height = resolve(height);
    }
    frames.push_back(std::move(f));
  }
  if (frames.empty())
    throw InputError(name + ": no frames (only blank lines and comments); expected one image[,height-map] per line");
  return frames;
}

std::vector<BatchFrame> ReadImageList(const std::string& path) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec))
    throw InputError("--images: the list file '" + path + "' does not exist or is not a file");
  // A list of many thousand frames is a few hundred kilobytes.
  constexpr std::uint64_t kMaxListBytes = std::uint64_t{64} << 20;
  std::istringstream in(ReadWholeFile(path, "the list file", kMaxListBytes, "the size limit of a list file"));
  return ParseImageList(in, path, fs::path(path).parent_path().string());
}

std::string FileStamp(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) return "missing";
  return std::to_string(static_cast<long long>(st.st_size)) + "@" + std::to_string(static_cast<long long>(st.st_mtim.tv_sec)) +
         "." + std::to_string(static_cast<long long>(st.st_mtim.tv_nsec));
}

std::string FrameInputStamp(const BatchFrame& frame) {
  return FileStamp(frame.image) + (frame.height.empty() ? std::string() : ";" + FileStamp(HeightMapFile(frame.height)));
}

std::vector<std::string> FrameFolderNames(const std::vector<BatchFrame>& frames) {
  std::set<std::string> taken = {kBatchSummaryCsv, kBatchSummaryJson, "", ".", ".."};
  std::vector<std::string> names;
  for (const BatchFrame& f : frames) {
    std::string stem = fs::path(f.image).stem().string();
    if (stem.empty() || stem == "." || stem == "..") stem = "frame";
    std::string name = stem;
    for (int k = 2; taken.count(name); ++k) name = stem + "_" + std::to_string(k);
    taken.insert(name);
    names.push_back(name);
  }
  return names;
}

int DefaultBatchWorkers(int threads, std::size_t frames) {
  return std::max(1, static_cast<int>(std::min<std::size_t>(static_cast<std::size_t>(std::max(1, threads)), frames)));
}

std::size_t BatchResult::failed() const {
  std::size_t n = 0;
  for (const FrameOutcome& f : frames) n += !f.ok;
  return n;
}

BatchResult InvertBatch(const std::vector<BatchFrame>& frames, const BatchOptions& options,
                        const BatchObserver& on_progress) {
  return BatchRun(frames, options, on_progress).Run();
}

namespace {

// Draws BatchProgress on a stream (BatchProgressPrinter).
class ProgressPrinter {
 public:
  ProgressPrinter(std::ostream& err, bool terminal) : err_(err), terminal_(terminal) {}
  void operator()(const BatchProgress& p) {
    const bool sampling = p.phase == BatchProgress::Phase::kSampling;
    const double rate = p.elapsed_s > 0 ? static_cast<double>(p.done) / p.elapsed_s : 0.0;
    const double eta = rate > 0 ? static_cast<double>(p.total - p.done) / rate : 0.0;
    std::ostringstream speed;
    speed << std::setprecision(3) << rate << " frames/s, " << std::fixed << std::setprecision(0) << p.elapsed_s
          << " s elapsed, ETA " << eta << " s";
    const char* what = sampling ? "sampling for the shared globals" : "frames";
    const FrameOutcome* f = p.frame;
    if (terminal_) {
      if (f && !f->ok) err_ << "\r\033[K" << "invert: " << f->folder << " failed: " << f->error << "\n";
      err_ << "\r\033[K" << "invert: " << what << " " << p.done << "/" << p.total << ", " << speed.str();
      if (p.done == p.total) err_ << "\n";
      err_.flush();
      return;
    }
    err_ << "invert: " << (sampling ? "sampled " : "frame ") << p.done << "/" << p.total;
    if (f) {
      err_ << " " << f->folder << ": ";
      if (f->ok)
        err_ << "ok, " << std::setprecision(3) << f->seconds << " s";
      else
        err_ << "failed: " << f->error;
    }
    err_ << " (" << speed.str() << ")\n";
    err_.flush();
  }

 private:
  std::ostream& err_;
  bool terminal_;
};

}  // namespace

BatchObserver BatchProgressPrinter(std::ostream& err, bool terminal, bool quiet) {
  if (quiet) return {};
  auto printer = std::make_shared<ProgressPrinter>(err, terminal);
  return [printer](const BatchProgress& p) { (*printer)(p); };
}

}  // namespace filmcolor
