#include "invert/joint_fit.h"

#include <omp.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <numeric>
#include <random>
#include <sstream>
#include <tuple>

#include "common/colour/ciede2000.h"
#include "common/core/dense_linear.h"
#include "common/core/errors.h"
#include "common/core/nan_order.h"
#include "common/core/statistics.h"
#include "common/table/axis_lookup.h"
#include "common/table/table_generator.h"
#include "common/core/timing.h"
#include "common/core/units.h"
#include "invert/brent_minimum.h"
#include "invert/camera.h"
#include "invert/clip_censoring.h"
#include "invert/column_search.h"
#include "invert/model_columns.h"
#include "invert/paired_stats.h"
#include "invert/nelder_mead.h"

namespace filmcolor {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using Clock = std::chrono::steady_clock;


// Between the nodes: the column's colours joined by straight segments in
// Lab (at the table's θm step the curve's sagitta is far below the
// colours' noise), the pixel projected onto the two segments beside its best
// node in the CIEDE2000 metric linearised there (Q, with B its bilinear
// form: t* = B(p − m, s)/Q(s)), and the exact ΔE00 to that point of each
// segment; the least of these and the node's.  This makes the minimum over
// θm continuous, so that the objective has no ripple at the θm step when
// many pixels share a colour (every facet flat), at up to two ΔE00
// evaluations more per pixel.
// The least distance and the column's point that has it (the node's
// colour or a chord's).
struct ColumnMatch {
  double delta_e00 = kInf;
  Vec3 lab{};
};
ColumnMatch BestMatchOverColumn(const Vec3& lab, const ColumnColours& column, int candidates, bool far_exhaustive,
                                std::vector<float>& q) {
  const auto [e_node, j] = ScreenedBestNode(lab, column, candidates, far_exhaustive, q);
  if (!std::isfinite(e_node)) return {e_node, {}};
  const Vec3& m = column.lab[j];
  const double wL = column.wL[j], qaa = column.qaa[j], qab = column.qab[j], qbb = column.qbb[j];
  const auto bilinear = [&](const Vec3& u, const Vec3& v) {
    return wL * u[0] * v[0] + qaa * u[1] * v[1] + 0.5 * qab * (u[1] * v[2] + u[2] * v[1]) + qbb * u[2] * v[2];
  };
  const Vec3 dp{lab[0] - m[0], lab[1] - m[1], lab[2] - m[2]};
  // Each chord's nearest point in the metric linearised at the node, then
  // the exact ΔE00 there: an upper bound on the distance to the chord, and
  // within a few per cent of it (test_joint_fit).  (The residual once
  // subtracted the linearised chord gain from the exact e_node²: where the
  // two metrics disagreed by more than that gain it read 0, so pixels
  // 0.4 ΔE00 off the column lay on it at some globals and not at others —
  // holes in the objective that the local search fell into, and fits of
  // one sample that spread 2–3 times their standard errors.)
  ColumnMatch best{e_node, m};
  for (const long side : {-1L, 1L}) {
    const long k = static_cast<long>(j) + side;
    if (k < 0 || k >= static_cast<long>(column.size())) continue;
    const std::size_t kk = static_cast<std::size_t>(k);
    // Only a segment between neighbouring θm nodes (no invalid node between).
    if (std::abs(static_cast<long>(column.theta_index[kk]) - static_cast<long>(column.theta_index[j])) != 1)
      continue;
    const Vec3 seg{column.lab[kk][0] - m[0], column.lab[kk][1] - m[1], column.lab[kk][2] - m[2]};
    const double len2 = bilinear(seg, seg), b = bilinear(dp, seg);
    if (!(len2 > 0) || !(b > 0)) continue;  // the projection falls outside this segment
    const double t = std::min(1.0, b / len2);
    const Vec3 on_chord{m[0] + t * seg[0], m[1] + t * seg[1], m[2] + t * seg[2]};
    const double e = DeltaE2000(lab, on_chord);
    if (e < best.delta_e00) best = {e, on_chord};
  }
  return best;
}
double BestOverColumn(const Vec3& lab, const ColumnColours& column, int candidates, bool far_exhaustive,
                      std::vector<float>& q) {
  return BestMatchOverColumn(lab, column, candidates, far_exhaustive, q).delta_e00;
}


}  // namespace


namespace {

// The fitted coordinates of the local search.
struct Coordinates {
  bool d0 = false, alpha = false, gain = false, film = false;
  bool wr = false, wb = false;  // the white-balance gains w_R, w_B (w_G = 1)
  std::size_t Count() const { return d0 + alpha + gain + film + wr + wb; }
};

// Globals as a point of the search: with the film index, D0 is carried as
// the optical thickness T = Re n_p(550)·D0 (see the file comment of joint_fit.h);
// wr, wb: the white-balance gains w_R, w_B (w_G = 1).
struct Globals {
  double p = 1, d0_nm = 0, alpha = 0, gain = 1;
  double wr = 1, wb = 1;
};


}  // namespace

double IntervalZ(double level) { return NormalQuantile(0.5 * (1 + level)); }

const char* FitObjectiveName(FitObjective o) { return o == FitObjective::kMean ? "mean" : "trimmed"; }

void CheckJointFitOptions(const JointFitOptions& o) {
  if (!(o.trim_fraction >= 0 && o.trim_fraction < 0.5))
    throw InputError("fit trim fraction: expected a share in [0, 0.5), got " + std::to_string(o.trim_fraction));
  if (o.coarse_pixels < 16) throw InputError("coarse fit sample: expected at least 16 pixels");
  if (o.coarse_d0_max < 2 || o.coarse_alpha_max < 2) throw InputError("coarse grid: expected at least 2 values per axis");
  if (o.profile_points < 3 || o.profile_points % 2 == 0)
    throw InputError("profile points: expected an odd count >= 3, got " + std::to_string(o.profile_points));
  if (!(o.interval_level > 0 && o.interval_level < 1))
    throw InputError("interval level: expected a two-sided confidence level in (0, 1), e.g. 0.95");
  if (o.noise_bias_replicates < 1 || o.noise_bias_replicates > 64)
    throw InputError("noise-bias replicates: expected 1 to 64, got " + std::to_string(o.noise_bias_replicates));
  if (!(o.noise_bias_identifiable_ratio > 0))
    throw InputError("noise-bias identifiable ratio: expected a value > 0");
  if (!(o.identifiable_de > 0) || !std::isfinite(o.identifiable_de))
    throw InputError("identifiability level: expected a finite Delta E00 > 0");
  if (!(o.interval_min_de >= 0) || !std::isfinite(o.interval_min_de))
    throw InputError("interval floor: expected a finite Delta E00 >= 0");
  if (!(o.mismatch_de > 0)) throw InputError("model-mismatch level: expected a Delta E00 > 0");
  if (o.screen_candidates < 0 || o.screen_candidates > 16)
    throw InputError("screen candidates: expected 0 (exhaustive) to 16");
  if (o.fit_film_index) CheckFilmIndexRange(o.film_index);
  if (o.fit_white_balance) {
    const Vec3& w = o.camera.gains;
    if (!(w[0] == 1.0 && w[1] == 1.0 && w[2] == 1.0)) {
      std::ostringstream os;
      os << "the camera profile (" << o.camera.source_id << ") fixes the gains at " << w[0] << ", " << w[1] << ", "
         << w[2] << "; expected gains 1, 1, 1 in a profile whose gains are fitted (set them to 1, or do not fit "
         << "the white balance)";
      throw QuantityError(kWhiteBalanceFitQuantity, os.str());
    }
    if (!(o.white_balance_lo > 0 && o.white_balance_lo < 1 && o.white_balance_hi > 1 &&
          std::isfinite(o.white_balance_hi)))
      throw QuantityError(kWhiteBalanceFitQuantity, "expected a gain range LO:HI with 0 < LO < 1 < HI");
    const int k = o.white_balance_grid;
    if (!(k == 0 || k == 1 || (k >= 3 && k <= 9 && k % 2 == 1)))
      throw QuantityError(kWhiteBalanceFitQuantity, "expected a coarse white-balance grid of 0 (gains 1), 1 (gains 1, "
                                                    "then refitted) or an odd 3 to 9 gains per channel, got " +
                                                        std::to_string(k));
    if (!(o.white_balance_grid_span > 0 && o.white_balance_grid_span < 1))
      throw QuantityError(kWhiteBalanceFitQuantity, "expected a coarse-grid span of the gains in (0, 1)");
    if (!(o.white_balance_identifiable_width > 0 && std::isfinite(o.white_balance_identifiable_width)))
      throw QuantityError(kWhiteBalanceFitQuantity, "expected an identifiable interval width > 0");
  }
}

PreparedSample PrepareSample(const FitSample& sample, const Vec3& white) {
  PreparedSample p;
  p.weight = sample.weight;
  p.xyz.reserve(sample.xyz_image.size());
  for (const Vec3& x : sample.xyz_image) p.xyz.push_back(PrepareScalableXyz({100 * x[0], 100 * x[1], 100 * x[2]}, white));
  return p;
}

PreparedSample PrepareSample(const FitSample& sample, const Vec3& white, const CameraProfile& camera) {
  FILMCOLOR_CHECK(camera.gains == (Vec3{1.0, 1.0, 1.0}));
  PreparedSample p = PrepareSample(sample, white);
  // The linear camera RGB back from XYZ_image = M · linear (+ N · roots):
  // M⁻¹, or Newton's method with N (camera_profile.h XyzToBalanced), the
  // inverse of what the camera decoder computed, to rounding.
  p.linear_rgb.reserve(sample.xyz_image.size());
  for (const Vec3& x : sample.xyz_image) p.linear_rgb.push_back(XyzToBalanced(camera, x));
  return p;
}

namespace {

// The pixel loop of BestResiduals as an orphaned worksharing loop, shared by
// the threads of the innermost enclosing region.  Callers inside another
// region's task (the coarse grid) must open an inactive region of their own
// (BestResiduals with threads = 1), or the loop would bind to that team.
void BestResidualsInto(const PreparedSample& sample, const ColumnColours& column, double gain, int candidates,
                       bool far_exhaustive, SampleResiduals& r, const WhiteBalanceTrial* white_balance = nullptr) {
  const std::size_t n = sample.xyz.size();
  std::vector<float> q;
  if (white_balance) {
    // XYZ_image = M · diag(w) · linear [+ N · roots] (camera_profile.h), then
    // XYZ_model = g · XYZ_image · 100: recomputed per colour at the trial w.
    FILMCOLOR_CHECK_EQ(sample.linear_rgb.size(), n);
    const Vec3& w = white_balance->gains;
#pragma omp for schedule(static)
    for (std::size_t i = 0; i < n; ++i) {
      const Vec3& rgb = sample.linear_rgb[i];
      const Vec3 xyz = BalancedToXyz(*white_balance->camera, {w[0] * rgb[0], w[1] * rgb[1], w[2] * rgb[2]});
      r.delta_e00[i] = BestOverColumn(XyzImageToLab(xyz, gain, white_balance->white), column, candidates,
                                      far_exhaustive, q);
    }
    return;
  }
  const double cbrt_gain = std::cbrt(gain);
#pragma omp for schedule(static)
  for (std::size_t i = 0; i < n; ++i) {
    // XYZ_model = g · XYZ_image · 100 (camera.h XyzImageToLab).
    r.delta_e00[i] =
        BestOverColumn(ScaledXyzToLab(sample.xyz[i], gain, cbrt_gain), column, candidates, far_exhaustive, q);
  }
}

}  // namespace

SampleResiduals BestResiduals(const PreparedSample& sample, const ColumnColours& column, double gain, int candidates,
                              int threads, bool far_exhaustive, const WhiteBalanceTrial* white_balance) {
  SampleResiduals r;
  r.delta_e00.resize(sample.xyz.size());
#pragma omp parallel num_threads(threads) if (threads > 1)
  BestResidualsInto(sample, column, gain, candidates, far_exhaustive, r, white_balance);
  return r;
}

double RobustMean(const std::vector<double>& residual, const std::vector<double>& weight, FitObjective objective,
                  double trim_fraction) {
  double sum = 0, wsum = 0;
  if (objective == FitObjective::kMean || trim_fraction <= 0) {
    for (std::size_t i = 0; i < residual.size(); ++i) {
      sum += weight[i] * residual[i];
      wsum += weight[i];
    }
    return wsum > 0 ? sum / wsum : kInf;
  }
  // Trimmed: the best (1 − trim) share of the weight, the boundary pixel
  // counted with the part of its weight that fits.
  // The boundary by a weighted quickselect (O(n); a sort was a tenth of
  // the local search): [lo, hi) holds the boundary, everything before lo is
  // kept whole.
  std::vector<std::pair<double, double>> e_w(residual.size());  // (residual, weight)
  for (std::size_t i = 0; i < residual.size(); ++i) e_w[i] = {residual[i], weight[i]};
  const double keep = (1 - trim_fraction) * std::accumulate(weight.begin(), weight.end(), 0.0);
  auto lo = e_w.begin(), hi = e_w.end();
  while (hi - lo > 1) {
    const auto mid = lo + (hi - lo) / 2;
    std::nth_element(lo, mid, hi, NanLast{});
    double w_low = 0, s_low = 0;  // [lo, mid)
    for (auto it = lo; it != mid; ++it) {
      w_low += it->second;
      s_low += it->first * it->second;
    }
    if (wsum + w_low < keep) {  // [lo, mid) kept whole; the boundary is at mid or after
      wsum += w_low;
      sum += s_low;
      lo = mid;
    } else {
      hi = mid;
    }
  }
  if (lo != e_w.end()) {
    const double w = std::min(lo->second, keep - wsum);
    if (w > 0) {
      sum += w * lo->first;
      wsum += w;
    }
  }
  return wsum > 0 ? sum / wsum : kInf;
}

namespace {

// One held global of a profile (step 3): its name in the summary, the
// profile's step, the axis bounds, the Globals member and whether it steps
// in log (the gain).
struct ProfileAxis {
  std::string name;
  double step, lo, hi;
  double Globals::*field;
  bool log;
};

// One point of a profile: the held value, the objective there and its paired
// difference to the optimum.
struct ProfilePoint {
  double value, objective;
  PairedStats stats;
  // Another fitted global sat at its search box's bound there (a table's
  // edge): the rise may be the bound's, not the data's.
  bool others_at_bound = false;
};

// The held global as a constraint on the search step d: d = A y + Δ·b with y
// the free directions, and the local quadratic model reduced to them (AᵀHA,
// Cholesky-factored when `quadratic`).
struct ProfileConstraint {
  std::vector<std::vector<double>> A;  // columns, each of size nx
  std::vector<double> b, aha;
  bool quadratic = false;
};

// FitJointGlobals (joint_fit.h, steps 1–3): the state the three steps share
// and the pieces they are made of.
class JointFitRun {
 public:
  JointFitRun(const Table& table, const FacetFilmModel& model, const CieData& cie, const FitSample& sample,
              const FitSample& coarse_sample, const JointFitOptions& o)
      : table_(table), ax_(table.axes), sample_(sample), o_(o), threads_(omp_get_max_threads()),
        prepared_(Prepare(sample, table, o)),
        coarse_prepared_(Prepare(coarse_sample, table, o)),
        fitted_{!o.d0_nm, !o.roughness, !o.gain, o.fit_film_index, o.fit_white_balance, o.fit_white_balance},
        film_model_(o.fit_film_index ? std::optional<FilmIndexModel>(o.film_index.model) : std::nullopt),
        source_(model, cie, ax_.theta_m_deg, film_model_, o.min_lightness) {
    fit_.sample_colours = sample.xyz_image.size();
    fit_.sampled_pixels = std::accumulate(sample.weight.begin(), sample.weight.end(), 0.0);
    fit_.sample_tiles = sample.tiles.empty() ? 0 : sample.tile_count;
    fit_.coarse_colours = coarse_sample.xyz_image.size();
  }

  // FitJointGlobalsNear (joint_fit.h): from `start`'s globals, Newton steps
  // on this sample's quadratic model, its sandwich standard errors, the
  // convergence left and, with the noise, the noise-bias correction; the
  // profiles hold the Wald intervals best ± z·SE.  No coarse grid, no
  // local search, no profile points, no θm-column resolution.
  JointFit RunFrom(const JointFit& start) {
    const auto t0 = Clock::now();
    SetUpLocalSearch();
    Globals g = fixed_;
    if (fitted_.d0) g.d0_nm = start.d0_nm;
    if (fitted_.alpha) g.alpha = start.roughness;
    if (fitted_.gain) g.gain = start.gain;
    if (!Feasible(g)) return fit_;
    // A short Nelder–Mead from the start on the subsample, polished on the
    // whole sample (a frame of another sample can sit a nanometre or more
    // away, beyond the quadratic model's reach: measured, one frame 1.5 nm
    // thicker than its batch stayed at the shared D0 with Newton steps alone).
    active_ = &subsample_;
    g = LocalSearch(g, fixed_, 0.5, kNearEvaluations).first;
    active_ = &prepared_;
    const auto [polished, f] = LocalSearch(g, fixed_, 0.25, kNearEvaluations / 2);
    SetOptimum(polished, f);
    all_ = fitted_;
    QuadraticModel();
    for (int k = 0; k < kNewtonSteps && NewtonStep(); ++k) QuadraticModel();
    NoiseBias();
    SimulatedBias();
    const double z = IntervalZ(o_.interval_level);
    std::vector<ProfileAxis> axes;
    if (fitted_.d0) axes.push_back({"d0_nm", 0.25, d0_lo_, d0_hi_, &Globals::d0_nm, false});
    if (fitted_.alpha) axes.push_back({"roughness", 1.0, a_lo_, a_hi_, &Globals::alpha, false});
    if (fitted_.gain) axes.push_back({"gain", 0.005, kGainSearchLo, kGainSearchHi, &Globals::gain, true});
    for (const ProfileAxis& a : axes) {
      GlobalProfile p;
      p.parameter = a.name;
      p.best = best_.*a.field;
      fit_.profiles.push_back(p);
    }
    const double cap = o_.objective == FitObjective::kTrimmed
                           ? TrimThreshold(ResidualsAt(best_).delta_e00, sample_.weight, o_.trim_fraction)
                           : kInf;
    Sandwich(cap, axes);
    const std::vector<double> remaining = NewtonDelta();
    for (const ProfileAxis& a : axes) {
      GlobalProfile* p = ProfileNamed(a.name);
      const std::optional<std::size_t> j = CarrierIndex(a.field);
      if (!p || !j) continue;
      p->resolution_convergence = remaining.empty() ? kNaN : InGlobalUnit(a.field, std::abs(remaining[*j]));
      p->resolution = p->resolution_convergence;
      p->lo = p->best - z * p->standard_error;
      p->hi = p->best + z * p->standard_error;
    }
    const std::vector<std::pair<double, double>> statistical = RecordStatisticalIntervals();
    ApplyNoiseBias();
    ApplySimulatedBias(statistical);
    fit_.profile_s = SecondsSince(t0);
    return fit_;
  }

  // Steps 1 and 2: the optimum, without its intervals (Finish adds them).
  JointFit Locate() {
    auto t0 = Clock::now();
    const std::vector<std::size_t> starts = CoarseGrid();
    fit_.coarse_s = SecondsSince(t0);
    fit_.coarse_evaluations = fit_.evaluations;

    t0 = Clock::now();
    LocalRefinement(starts);
    fit_.local_s = SecondsSince(t0);
    fit_.local_evaluations = fit_.evaluations - fit_.coarse_evaluations;
    return fit_;
  }

  // Step 2 again from another sample's optimum (`located`: Locate on a
  // larger sample, whose coarse grid this fit reports as its own), then
  // step 3.  Used after colours near a clip are left out (clip_censoring.h):
  // the optimum moves by a few standard errors, well inside one coarse cell.
  JointFit FinishFrom(const JointFit& located) {
    const auto t0 = Clock::now();
    fit_.coarse_d0_nm = located.coarse_d0_nm;
    fit_.coarse_roughness = located.coarse_roughness;
    fit_.coarse_objective = located.coarse_objective;
    fit_.coarse_gain = located.coarse_gain;
    fit_.coarse_colours = located.coarse_colours;
    fit_.coarse_s = located.coarse_s;
    fit_.coarse_evaluations = located.coarse_evaluations;
    fit_.start_objective = located.start_objective;
    for (double v : located.coarse_d0_nm) cd0_.push_back(NearestIndex(ax_.d0_nm, v));
    for (double v : located.coarse_roughness) ca_.push_back(NearestIndex(ax_.roughness, v));
    SetUpLocalSearch();
    Globals g = fixed_;
    if (fitted_.d0) g.d0_nm = located.d0_nm;
    if (fitted_.alpha) g.alpha = located.roughness;
    if (fitted_.gain) g.gain = located.gain;
    if (fitted_.film) g.p = located.film_parameter;
    if (fitted_.wr) g.wr = located.white_balance[0];
    if (fitted_.wb) g.wb = located.white_balance[2];
    active_ = &subsample_;
    g = LocalSearch(g, fixed_, 0.5, kNearEvaluations).first;
    active_ = &prepared_;
    auto [g1, f1] = LocalSearch(g, fixed_, 0.25, 60);
    auto [g2, f2] = LocalSearch(g1, fixed_, 0.25, 40);  // a short restart, as in step 2
    if (f2 > f1) {
      g2 = g1;
      f2 = f1;
    }
    SetOptimum(g2, f2);
    fit_.local_s = located.local_s + SecondsSince(t0);
    fit_.local_evaluations = located.local_evaluations + fit_.evaluations;
    fit_.evaluations += located.evaluations;
    return Finish();
  }

  // Step 3 at the optimum of Locate or FinishFrom: the profiles, intervals
  // and the noise-bias correction.
  JointFit Finish() {
    const auto t0 = Clock::now();
    Profiles();
    // A profile point below the optimum means the local search stopped in a
    // shallow side basin of a flat valley (seen on a scene with 86 % of its
    // pixels saturated: D0 107.0 where 103 fits better by 1e-3 ΔE00): polish
    // from that point and redo the profiles, at most twice.
    const double improvement = std::max(kMinProfileImprovement, 0.1 * o_.identifiable_de);
    for (int restart = 0; restart < 2 && better_f_ < best_f_ - improvement; ++restart) {
      const Globals start = better_;
      better_f_ = kInf;
      const auto [g, f] = LocalSearch(start, fixed_, 0.25, 100);
      if (!(f < best_f_)) break;
      SetOptimum(g, f);
      ++fit_.profile_restarts;
      fit_.profiles.clear();
      Profiles();
    }
    const std::vector<std::pair<double, double>> statistical = RecordStatisticalIntervals();
    ApplyNoiseBias();
    ApplySimulatedBias(statistical);
    fit_.profile_s = SecondsSince(t0);
    return fit_;
  }

 private:
  static Vec3 TableWhite(const Table& table) { return {table.white_xyz[0], table.white_xyz[1], table.white_xyz[2]}; }
  // With the white-balance fit each colour also keeps its linear camera RGB.
  static PreparedSample Prepare(const FitSample& sample, const Table& table, const JointFitOptions& o) {
    return o.fit_white_balance ? PrepareSample(sample, TableWhite(table), o.camera)
                               : PrepareSample(sample, TableWhite(table));
  }
  // The trial gains of an evaluation at g (w_G = 1).
  WhiteBalanceTrial Trial(const Globals& g) const {
    return WhiteBalanceTrial{&o_.camera, Vec3{g.wr, 1.0, g.wb}, TableWhite(table_)};
  }

  // ---- Step 1: the coarse grid on the table's nodes ------------------------

  // Step 1 locates the basin only: far pixels keep the screen's (upper)
  // value there instead of the exhaustive one (see BestResiduals), and at
  // most kCoarseCandidates nodes per pixel get the exact ΔE00 — away from
  // the basin every pixel is far and passes many candidates, which made
  // the exact evaluations most of the step's cost.
  double CoarseObjective(const PreparedSample& s, const ColumnColours& column, double g, int nthreads) const {
    constexpr int kCoarseCandidates = 2;
    const SampleResiduals r =
        BestResiduals(s, column, g, std::min(o_.screen_candidates, kCoarseCandidates), nthreads, false);
    return RobustMean(r.delta_e00, s.weight, o_.objective, o_.trim_fraction);
  }

  // The coarse sample at white-balance gains (w_R, 1, w_B), with its cube
  // roots cached (the grid's cells then cost what they cost without the fit).
  PreparedSample CoarseSampleAt(double wr, double wb) const {
    FitSample s;
    s.weight = coarse_prepared_.weight;
    for (const Vec3& rgb : coarse_prepared_.linear_rgb)
      s.xyz_image.push_back(BalancedToXyz(o_.camera, {wr * rgb[0], rgb[1], wb * rgb[2]}));
    return PrepareSample(s, TableWhite(table_));
  }

  // The grid's cells [iD0][iα] and each one's best gain; returns the
  // starting cells of step 2.
  std::vector<std::size_t> CoarseGrid() {
    const auto strided = [](std::size_t n, std::size_t max_values) {
      std::vector<std::size_t> idx;
      const std::size_t stride = std::max<std::size_t>(1, (n - 1 + max_values - 2) / (max_values - 1));
      for (std::size_t i = 0; i < n; i += stride) idx.push_back(i);
      if (idx.back() != n - 1) idx.push_back(n - 1);
      return idx;
    };
    cd0_ = o_.d0_nm ? std::vector<std::size_t>{NearestIndex(ax_.d0_nm, *o_.d0_nm)}
                    : strided(ax_.nD0(), o_.coarse_d0_max);
    ca_ = o_.roughness ? std::vector<std::size_t>{NearestIndex(ax_.roughness, *o_.roughness)}
                       : strided(ax_.nAlpha(), o_.coarse_alpha_max);
    for (std::size_t i : cd0_) fit_.coarse_d0_nm.push_back(ax_.d0_nm[i]);
    for (std::size_t k : ca_) fit_.coarse_roughness.push_back(ax_.roughness[k]);
    const std::size_t cells = cd0_.size() * ca_.size();
    fit_.coarse_objective.assign(cells, kNaN);
    fit_.coarse_gain.assign(cells, kNaN);
    // The gain's bracket: a wide scan (global_fit.h FitGain) at the middle cell.
    double g_lo = kGainSearchLo, g_hi = kGainSearchHi;
    if (!o_.gain) {
      const ColumnColours mid = TableColumnColours(table_, cd0_[cd0_.size() / 2], ca_[ca_.size() / 2]);
      const GainFit g0 = FitGain([&](double g) { return CoarseObjective(coarse_prepared_, mid, g, threads_); },
                                 kGainSearchLo, kGainSearchHi);
      fit_.evaluations += g0.evaluations;
      g_lo = std::max(kGainSearchLo, g0.gain / 3);
      g_hi = std::min(kGainSearchHi, g0.gain * 3);
    }
    coarse_wr_.assign(cells, 1.0);
    coarse_wb_.assign(cells, 1.0);
    EvaluateCoarseCells(coarse_prepared_, g_lo, g_hi, fit_.coarse_objective, fit_.coarse_gain);
    if (o_.fit_white_balance && o_.white_balance_grid == 1) {
      // At gains 1 the colours are off by the white balance, and so may be
      // the best cell; so once more at the gains fitted at that cell.
      // Measured (white_balance_study --quick, wb_theta05_grid0 against
      // wb_theta05: a 0.5° θm table, facets peaked at 0°, D0 110 nm): the
      // grid at gains 1 alone started step 2 in a local minimum 0.0066 ΔE00
      // above this one, D0 1.8 nm off.  The cost: twice step 1's.
      const std::size_t best = StartingCells().front();
      const auto [wr, wb] = CoarseWhiteBalanceAt(best);
      MergeCoarseCells(CoarseSampleAt(wr, wb), wr, wb, g_lo, g_hi);
    } else if (o_.fit_white_balance && o_.white_balance_grid >= 3) {
      // The gains on the grid too: w_R, w_B each on k log-spaced values
      // within ±span of 1, per cell the best of the k² (k² × step 1's cost).
      const int half = o_.white_balance_grid / 2;
      const double log_span = std::log1p(o_.white_balance_grid_span);
      for (int i = -half; i <= half; ++i)
        for (int j = -half; j <= half; ++j) {
          if (i == 0 && j == 0) continue;  // evaluated above
          const double wr = std::clamp(std::exp(log_span * i / half), o_.white_balance_lo, o_.white_balance_hi);
          const double wb = std::clamp(std::exp(log_span * j / half), o_.white_balance_lo, o_.white_balance_hi);
          MergeCoarseCells(CoarseSampleAt(wr, wb), wr, wb, g_lo, g_hi);
        }
    }
    return StartingCells();
  }

  // The white balance (and gain) that fit the coarse sample best at one
  // cell's table column: Nelder–Mead in (log g, log w_R, log w_B) from
  // (the cell's gain, 1, 1).
  std::pair<double, double> CoarseWhiteBalanceAt(std::size_t cell) {
    const ColumnColours column = TableColumnColours(table_, cd0_[cell / ca_.size()], ca_[cell % ca_.size()]);
    NelderMeadOptions nm;
    nm.x_tolerance = {1e-3, 1e-3, 1e-3};  // 0.1 %: far below a coarse cell's reach
    nm.f_tolerance = 1e-5;
    nm.max_evaluations = 150;
    const auto inside = [&](double w) { return w >= o_.white_balance_lo && w <= o_.white_balance_hi; };
    const NelderMeadResult r = NelderMeadMinimum(
        [&](const std::vector<double>& x) {
          const double g = o_.gain.value_or(std::exp(x[0])), wr = std::exp(x[1]), wb = std::exp(x[2]);
          if (!inside(wr) || !inside(wb) || g < kGainSearchLo || g > kGainSearchHi) return kInf;
          return CoarseObjective(CoarseSampleAt(wr, wb), column, g, threads_);
        },
        {std::log(fit_.coarse_gain[cell]), 0.0, 0.0}, {0.03, 0.05, 0.05}, nm);
    fit_.evaluations += r.evaluations;
    return {std::exp(r.x[1]), std::exp(r.x[2])};
  }

  // Step 1's cells at gains (w_R, 1, w_B) on `sample`: each cell keeps the
  // lower objective (and its gains).
  void MergeCoarseCells(const PreparedSample& sample, double wr, double wb, double g_lo, double g_hi) {
    const std::size_t cells = fit_.coarse_objective.size();
    std::vector<double> objective(cells, kNaN), gain(cells, kNaN);
    EvaluateCoarseCells(sample, g_lo, g_hi, objective, gain);
    for (std::size_t c = 0; c < cells; ++c)
      if (!std::isnan(objective[c]) &&
          (std::isnan(fit_.coarse_objective[c]) || objective[c] < fit_.coarse_objective[c])) {
        fit_.coarse_objective[c] = objective[c];
        fit_.coarse_gain[c] = gain[c];
        coarse_wr_[c] = wr;
        coarse_wb_[c] = wb;
      }
  }

  // Per α column, D0 ascending: each cell's gain by Brent's method in log g
  // on ±15 % around the previous cell's (the gain varies smoothly with D0),
  // on the whole bracket [g_lo, g_hi] for the first cell and whenever the
  // minimum lands at the narrow bracket's end.
  // Each α column is split into two runs of D0 (each warm-started within
  // itself), so that the tasks outnumber the threads and balance: five
  // columns on two threads left one idle for a fifth of the step.
  void EvaluateCoarseCells(const PreparedSample& sample, double g_lo, double g_hi, std::vector<double>& objective,
                           std::vector<double>& gain) {
    int coarse_evals = 0;
    const std::size_t runs = cd0_.size() >= 8 ? 2 : 1, run_length = (cd0_.size() + runs - 1) / runs;
#pragma omp parallel for schedule(dynamic, 1) reduction(+ : coarse_evals)
    for (std::size_t task = 0; task < ca_.size() * runs; ++task) {
      const std::size_t k = task / runs, i_begin = (task % runs) * run_length;
      const std::size_t i_end = std::min(cd0_.size(), i_begin + run_length);
      double g_prev = kNaN;
      for (std::size_t i = i_begin; i < i_end; ++i) {
        const std::size_t cell = i * ca_.size() + k;
        const ColumnColours column = TableColumnColours(table_, cd0_[i], ca_[k]);
        if (column.size() == 0) continue;
        const auto f = [&](double g) { return CoarseObjective(sample, column, g, 1); };
        if (o_.gain) {
          objective[cell] = f(*o_.gain);
          gain[cell] = *o_.gain;
          ++coarse_evals;
          continue;
        }
        const auto search = [&](double lo, double hi) {
          return BrentMinimum([&](double lg) { return f(std::exp(lg)); }, std::log(lo), std::log(hi), 2e-3,
                              &coarse_evals);
        };
        constexpr double kWarm = 1.15;
        std::pair<double, double> r;
        bool whole = std::isnan(g_prev);
        if (!whole) {
          const double lo = std::max(g_lo, g_prev / kWarm), hi = std::min(g_hi, g_prev * kWarm);
          r = search(lo, hi);
          whole = (r.first < std::log(lo) + 0.01 && lo > g_lo) || (r.first > std::log(hi) - 0.01 && hi < g_hi);
        }
        if (whole) r = search(g_lo, g_hi);
        objective[cell] = r.second;
        gain[cell] = g_prev = std::exp(r.first);
      }
    }
    fit_.evaluations += coarse_evals;
  }

  // Starting cells: the best, and the best outside its neighbourhood when
  // nearly as good (another basin).
  std::vector<std::size_t> StartingCells() const {
    const std::vector<double>& objective = fit_.coarse_objective;
    const std::size_t cells = objective.size();
    std::vector<std::size_t> starts;
    std::size_t best = cells;
    for (std::size_t c = 0; c < cells; ++c)
      if (!std::isnan(objective[c]) && (best == cells || objective[c] < objective[best])) best = c;
    if (best == cells) throw InputError("no valid table node in any D0 and roughness cell: cannot fit the globals");
    starts.push_back(best);
    std::size_t second = cells;
    for (std::size_t c = 0; c < cells; ++c) {
      if (std::isnan(objective[c])) continue;
      const long di = static_cast<long>(c / ca_.size()) - static_cast<long>(best / ca_.size());
      const long dk = static_cast<long>(c % ca_.size()) - static_cast<long>(best % ca_.size());
      if (std::abs(di) <= 1 && std::abs(dk) <= 1) continue;
      if (second == cells || objective[c] < objective[second]) second = c;
    }
    if (second != cells && objective[second] < 1.15 * objective[best]) starts.push_back(second);
    return starts;
  }

  // ---- Step 2: continuous local refinement ---------------------------------

  // Search vector ↔ globals.  Coordinates, in order when fitted: p, D0 (or
  // T with the film index), α, log g.
  Globals Decode(const std::vector<double>& x, const Globals& fixed, const Coordinates& c) {
    Globals g = fixed;
    std::size_t j = 0;
    if (c.film) g.p = x[j++];
    if (c.d0) {
      g.d0_nm = x[j++];
      if (c.film) g.d0_nm /= source_.FilmIndex550(g.p);
    }
    if (c.alpha) g.alpha = x[j++];
    if (c.gain) g.gain = std::exp(x[j++]);
    if (c.wr) g.wr = std::exp(x[j++]);
    if (c.wb) g.wb = std::exp(x[j++]);
    return g;
  }
  std::vector<double> Encode(const Globals& g, const Coordinates& c) {
    std::vector<double> x;
    if (c.film) x.push_back(g.p);
    if (c.d0) x.push_back(c.film ? g.d0_nm * source_.FilmIndex550(g.p) : g.d0_nm);
    if (c.alpha) x.push_back(g.alpha);
    if (c.gain) x.push_back(std::log(g.gain));
    if (c.wr) x.push_back(std::log(g.wr));
    if (c.wb) x.push_back(std::log(g.wb));
    return x;
  }
  bool Feasible(const Globals& g) const {
    return g.p >= p_lo_ && g.p <= p_hi_ && g.d0_nm >= d0_lo_ && g.d0_nm <= d0_hi_ && g.alpha >= a_lo_ &&
           g.alpha <= a_hi_ && g.gain >= kGainSearchLo && g.gain <= kGainSearchHi && g.wr >= w_lo_ &&
           g.wr <= w_hi_ && g.wb >= w_lo_ && g.wb <= w_hi_;
  }
  SampleResiduals ResidualsAt(const Globals& g) { return ResidualsWith(source_, g); }
  // The same with the columns of `source` (step 3's finer θm column).
  SampleResiduals ResidualsWith(ColumnSource& source, const Globals& g) {
    ++fit_.evaluations;
    // One parallel region per evaluation (the local search makes hundreds):
    // on a machine whose cores are busy, every fork and join waits for a
    // descheduled thread, so the regions, not the work, set the time.
    source.SetThickness(g.p, g.d0_nm);
    ColumnColours column;
    SampleResiduals r;
    r.delta_e00.resize(active_->xyz.size());
    const WhiteBalanceTrial trial = Trial(g);
    const WhiteBalanceTrial* white_balance = o_.fit_white_balance ? &trial : nullptr;
#pragma omp parallel num_threads(threads_) if (threads_ > 1)
    {
      source.ColumnAt(g.alpha, column);
      BestResidualsInto(*active_, column, g.gain, o_.screen_candidates, true, r, white_balance);
    }
    return r;
  }
  double ObjectiveAt(const Globals& g) {
    if (!Feasible(g)) return kInf;
    return RobustMean(ResidualsAt(g).delta_e00, active_->weight, o_.objective, o_.trim_fraction);
  }
  // Nelder–Mead's initial steps and tolerances in the fitted coordinates.
  std::pair<std::vector<double>, std::vector<double>> StepsFor(const Globals& g, double scale) {
    std::vector<double> s, tol;
    if (fitted_.film) {
      s.push_back(scale * 0.01);
      tol.push_back(5e-5);
    }
    if (fitted_.d0) {
      const double n = fitted_.film ? source_.FilmIndex550(g.p) : 1.0;
      s.push_back(scale * n * std::max(0.25, 0.5 * d0_cell_));
      tol.push_back(n * 0.005);
    }
    if (fitted_.alpha) {
      s.push_back(scale * std::max(0.5, 0.5 * a_cell_));
      tol.push_back(0.025);
    }
    if (fitted_.gain) {
      s.push_back(scale * 0.03);
      tol.push_back(1.25e-4);
    }
    for (const bool w : {fitted_.wr, fitted_.wb})
      if (w) {  // log w_R, log w_B, as log g
        s.push_back(scale * 0.03);
        tol.push_back(1.25e-4);
      }
    // The tolerances are about a third of a standard error of a 4096-pixel
    // 8-bit frame (0.018 nm, 0.06, 0.02 % in g), and the Newton steps
    // polish from there; at four times these (the tolerances before), fits
    // of one sample from other starts stopped a few standard errors apart.
    return std::make_pair(s, tol);
  }
  // Nelder–Mead over the fitted coordinates from `start`, the others from
  // `fixed`; loose: the tolerances × this (the profiles' re-optimisations).
  std::pair<Globals, double> LocalSearch(const Globals& start, const Globals& fixed, double scale, int max_evals,
                                         double loose = 1.0) {
    const auto [step, tol] = StepsFor(start, scale);
    NelderMeadOptions nm;
    nm.x_tolerance = tol;
    for (double& t : nm.x_tolerance) t *= loose;
    nm.f_tolerance = 1e-5;
    nm.max_evaluations = max_evals;
    const NelderMeadResult r = NelderMeadMinimum(
        [&](const std::vector<double>& x) { return ObjectiveAt(Decode(x, fixed, fitted_)); }, Encode(start, fitted_),
        step, nm);
    return std::make_pair(Decode(r.x, fixed, fitted_), r.f);
  }

  // The box of the search and the coarse cells' sizes; the subsample.
  void SetUpLocalSearch() {
    const double p_identity = film_model_ && *film_model_ == FilmIndexModel::kVoidFraction ? 0.0 : 1.0;
    d0_lo_ = ax_.d0_nm.front();
    d0_hi_ = ax_.d0_nm.back();
    a_lo_ = ax_.roughness.front();
    a_hi_ = ax_.roughness.back();
    p_lo_ = o_.fit_film_index ? o_.film_index.lo : p_identity;
    p_hi_ = o_.fit_film_index ? o_.film_index.hi : p_identity;
    w_lo_ = o_.fit_white_balance ? o_.white_balance_lo : 1.0;
    w_hi_ = o_.fit_white_balance ? o_.white_balance_hi : 1.0;
    d0_cell_ = cd0_.size() > 1 ? ax_.d0_nm[cd0_[1]] - ax_.d0_nm[cd0_[0]] : 1.0;
    a_cell_ = ca_.size() > 1 ? ax_.roughness[ca_[1]] - ax_.roughness[ca_[0]] : 1.0;
    fixed_.p = p_identity;
    fixed_.d0_nm = o_.d0_nm.value_or(0);
    fixed_.alpha = o_.roughness.value_or(0);
    fixed_.gain = o_.gain.value_or(1);
    // The local search first converges on a subsample of the fit sample's
    // colours (every k-th, at most kLocalColours, weights kept), then the
    // whole sample polishes from there: most evaluations at a fraction of the
    // cost, the answer and everything after it from the whole sample.
    constexpr std::size_t kLocalColours = 1024;
    const std::size_t stride = std::max<std::size_t>(1, (prepared_.xyz.size() + kLocalColours - 1) / kLocalColours);
    for (std::size_t i = 0; i < prepared_.xyz.size(); i += stride) {
      subsample_.xyz.push_back(prepared_.xyz[i]);
      subsample_.weight.push_back(prepared_.weight[i]);
      if (o_.fit_white_balance) subsample_.linear_rgb.push_back(prepared_.linear_rgb[i]);
    }
    active_ = &prepared_;
  }

  // From the starting cells to the optimum (best_, best_f_) and its flags.
  void LocalRefinement(const std::vector<std::size_t>& starts) {
    SetUpLocalSearch();
    best_ = fixed_;
    best_f_ = kInf;
    const int max_evals = fitted_.Count() >= 4 ? 500 : 300;
    if (fitted_.Count() == 0) best_f_ = ObjectiveAt(best_);
    // Every start converges on the subsample; only the best of them is
    // polished on the whole sample (the subsample's objectives are comparable,
    // and a second basin that loses there does not win by 0.25 of a step).
    if (fitted_.Count() > 0) {
      active_ = &subsample_;
      Globals sub_best = fixed_;
      double sub_best_f = kInf;
      for (std::size_t s : starts) {
        Globals g = fixed_;
        g.d0_nm = o_.d0_nm.value_or(ax_.d0_nm[cd0_[s / ca_.size()]]);
        g.alpha = o_.roughness.value_or(ax_.roughness[ca_[s % ca_.size()]]);
        g.gain = o_.gain.value_or(fit_.coarse_gain[s]);
        g.wr = coarse_wr_[s];
        g.wb = coarse_wb_[s];
        if (s == starts.front()) {
          active_ = &prepared_;
          fit_.start_objective = ObjectiveAt(g);
          active_ = &subsample_;
        }
        const auto [g0, f0] = LocalSearch(g, fixed_, 1.0, max_evals / 2);
        if (f0 < sub_best_f) {
          sub_best = g0;
          sub_best_f = f0;
        }
      }
      active_ = &prepared_;
      auto [g1, f1] = LocalSearch(sub_best, fixed_, 0.25, 60);  // the whole sample, from the subsample's optimum
      auto [g2, f2] = LocalSearch(g1, fixed_, 0.25, 40);        // a short restart (Nelder–Mead can stall)
      if (f2 > f1) {
        g2 = g1;
        f2 = f1;
      }
      best_ = g2;
      best_f_ = f2;
    }
    SetOptimum(best_, best_f_);
  }

  // The optimum's globals and flags in fit_.
  void SetOptimum(const Globals& g, double f) {
    best_ = g;
    best_f_ = f;
    fit_.d0_nm = best_.d0_nm;
    fit_.roughness = best_.alpha;
    fit_.gain = best_.gain;
    fit_.objective = best_f_;
    fit_.film_model = film_model_;
    fit_.film_parameter = best_.p;
    fit_.film_index_550 = source_.FilmIndex550(best_.p);
    const auto near = [](double v, double bound, double scale) { return std::abs(v - bound) <= 0.01 * scale; };
    fit_.d0_at_edge =
        fitted_.d0 && ax_.nD0() > 1 && (near(best_.d0_nm, d0_lo_, d0_cell_) || near(best_.d0_nm, d0_hi_, d0_cell_));
    fit_.roughness_at_edge =
        fitted_.alpha && ax_.nAlpha() > 1 && (near(best_.alpha, a_lo_, a_cell_) || near(best_.alpha, a_hi_, a_cell_));
    fit_.gain_at_bound = fitted_.gain && (best_.gain < 1.01 * kGainSearchLo || best_.gain > 0.99 * kGainSearchHi);
    fit_.film_at_bound =
        fitted_.film && (near(best_.p, p_lo_, p_hi_ - p_lo_) || near(best_.p, p_hi_, p_hi_ - p_lo_));
    fit_.model_mismatch = !(best_f_ <= o_.mismatch_de);
    fit_.white_balance_fitted = o_.fit_white_balance;
    fit_.white_balance = {best_.wr, 1.0, best_.wb};
    const auto at_w_bound = [&](double w) { return w < w_lo_ * 1.001 || w > w_hi_ / 1.001; };
    fit_.white_balance_at_bound = o_.fit_white_balance && (at_w_bound(best_.wr) || at_w_bound(best_.wb));
  }

  // ---- Step 3: profiles and intervals --------------------------------------

  void Profiles() {
    all_ = fitted_;
    QuadraticModel();
    // Newton steps on the quadratic model (at most kNewtonSteps, each kept
    // only where F falls): Nelder–Mead stops within its tolerances (0.02 nm,
    // 0.1, 5e-4 in log g), which on 16-bit frames are many standard errors
    // and on 8-bit ones about one (measured: scripts/interval_coverage, the
    // errors' spread 1.4–3.6 standard errors before these steps).
    for (int k = 0; k < kNewtonSteps && NewtonStep(); ++k) QuadraticModel();
    NoiseBias();
    SimulatedBias();
    const SampleResiduals at_best = ResidualsAt(best_);
    const double cap = o_.objective == FitObjective::kTrimmed
                           ? TrimThreshold(at_best.delta_e00, sample_.weight, o_.trim_fraction)
                           : kInf;
    std::vector<ProfileAxis> axes;
    if (fitted_.d0) axes.push_back({"d0_nm", 0.25, d0_lo_, d0_hi_, &Globals::d0_nm, false});
    if (fitted_.alpha)
      axes.push_back({"roughness", std::max(0.5, 0.25 * a_cell_), a_lo_, a_hi_, &Globals::alpha, false});
    if (fitted_.gain) axes.push_back({"gain", 0.005, kGainSearchLo, kGainSearchHi, &Globals::gain, true});
    if (fitted_.film)
      axes.push_back(
          {"film_index", film_model_ == FilmIndexModel::kScale ? 0.0025 : 0.01, p_lo_, p_hi_, &Globals::p, false});
    // The gains in log steps of 0.5 % (as g).
    if (fitted_.wr) axes.push_back({"white_balance_r", 0.005, w_lo_, w_hi_, &Globals::wr, true});
    if (fitted_.wb) axes.push_back({"white_balance_b", 0.005, w_lo_, w_hi_, &Globals::wb, true});
    for (const ProfileAxis& a : axes) fit_.profiles.push_back(Profile(a, at_best, cap));
    Sandwich(cap, axes);
    if (o_.resolution) Resolution(axes);
    // A global is at the table's edge when its optimum is, or when its
    // interval or its identifiability range reaches the axis' end: the
    // table may be cutting the answer.
    for (const GlobalProfile& p : fit_.profiles) {
      const auto reaches = [&](double lo, double hi) {
        return std::min(p.lo, p.identifiable_lo) <= lo + 1e-9 || std::max(p.hi, p.identifiable_hi) >= hi - 1e-9;
      };
      if (p.parameter == "d0_nm" && ax_.nD0() > 1) fit_.d0_at_edge = fit_.d0_at_edge || reaches(d0_lo_, d0_hi_);
      if (p.parameter == "roughness" && ax_.nAlpha() > 1)
        fit_.roughness_at_edge = fit_.roughness_at_edge || reaches(a_lo_, a_hi_);
      if (p.parameter == "film_index") fit_.film_at_bound = fit_.film_at_bound || reaches(p_lo_, p_hi_);
      if (p.parameter == "white_balance_r" || p.parameter == "white_balance_b")
        fit_.white_balance_at_bound = fit_.white_balance_at_bound || reaches(w_lo_, w_hi_);
    }
    // A gain is identifiable only where its interval is also narrow: within
    // a factor 1 ± white_balance_identifiable_width of its geometric centre.
    // Measured (bench/results/white_balance_study{,_quick}.txt, θm step
    // 0.1°): where the colours determine the gains the intervals are
    // ±0.25–1.44 %; where they span a narrow range (facets peaked at 0°, D0
    // 126 nm) the interval stays closed but spans ±3.2 % and more, and the
    // optimum wanders inside it.
    for (GlobalProfile& p : fit_.profiles)
      if ((p.parameter == "white_balance_r" || p.parameter == "white_balance_b") && p.identifiable_lo > 0)
        p.identifiable = p.identifiable && 0.5 * std::log(p.identifiable_hi / p.identifiable_lo) <=
                                               std::log1p(o_.white_balance_identifiable_width);
    // Where the quadratic model has no positive definite Hessian (a flat
    // direction of the objective) and one global is not identifiable, no
    // global is: each lies wherever that global's valley put it, and a
    // profile, local, need not follow the valley (an all-flat frame: D0 at
    // 100 nm for 118, α 13.9 in [11.3, 14.9] for 30, its profile rising
    // beyond 19 where the valley had turned away).  Those the rule adds
    // report the whole search range, open, as their range.
    const bool any_unidentified = std::any_of(fit_.profiles.begin(), fit_.profiles.end(),
                                              [](const GlobalProfile& p) { return !p.identifiable; });
    if (any_unidentified && InverseHessian().empty())
      for (std::size_t i = 0; i < fit_.profiles.size() && i < axes.size(); ++i) {
        GlobalProfile& p = fit_.profiles[i];
        if (!p.identifiable) continue;
        p.identifiable = false;
        p.identifiable_lo = axes[i].lo;
        p.identifiable_hi = axes[i].hi;
        p.identifiable_lo_open = p.identifiable_hi_open = true;
      }
    // A global the data cannot pin reports its identifiability range as its
    // interval: the statistical one is then narrow around an optimum that
    // small systematic effects placed.
    for (GlobalProfile& p : fit_.profiles)
      if (!p.identifiable) {
        p.lo = p.identifiable_lo;
        p.hi = p.identifiable_hi;
        p.lo_open = p.identifiable_lo_open;
        p.hi_open = p.identifiable_hi_open;
        p.interval_is_identifiability_range = true;
      }
  }

  // The local quadratic model of F at the optimum in the search coordinates
  // (central differences, steps about the intervals' half-widths): the
  // profiles' other globals are predicted by minimising it with the held
  // one fixed (d_o = −H_oo⁻¹ (g_o + H_oc Δ) for a held search coordinate;
  // D0 with the film index, not a search coordinate there, through the
  // linearised constraint of Constraint), and F is evaluated there — one
  // evaluation per profile point instead of a re-optimisation.  Where the
  // reduced Hessian is not positive definite (a flat valley), each point is
  // re-optimised by Nelder–Mead instead; points beyond the profile's grid are
  // polished by a short Nelder–Mead from the prediction.
  // At a bound of the box (the optimum at a table edge) the differences are
  // one-sided: three points on the feasible side (second-order accurate
  // gradient, first-order curvature), and the cross terms on that side.
  void QuadraticModel() {
    x_best_ = Encode(best_, all_);
    const std::size_t nx = x_best_.size();
    std::vector<double> hx;
    // Steps of about 6–10 standard errors of a 4096-pixel 8-bit frame.  At
    // 2.5 times these a pixel's colour moves by about its noise distance,
    // where a distance is no longer quadratic: the secant scores and
    // curvature were too flat and the standard errors of α and g 20 % low
    // (a Monte Carlo over noise draws, test_joint_fit).
    if (all_.film) hx.push_back(film_model_ == FilmIndexModel::kScale ? 0.001 : 0.004);
    if (all_.d0) hx.push_back(0.1 * (all_.film ? source_.FilmIndex550(best_.p) : 1.0));
    if (all_.alpha) hx.push_back(0.4);
    if (all_.gain) hx.push_back(0.002);
    if (all_.wr) hx.push_back(0.002);
    if (all_.wb) hx.push_back(0.002);
    grad_.assign(nx, 0.0);
    hess_.assign(nx * nx, 0.0);
    hx_ = hx;
    score_plus_.assign(nx, {});
    score_minus_.assign(nx, {});
    const auto f_at = [&](std::vector<double> x) { return ObjectiveAt(Decode(x, best_, all_)); };
    // The same, keeping the per-pixel residuals (the scores of Sandwich).
    const auto f_keep = [&](std::vector<double> x, std::vector<double>& residuals) {
      const Globals g = Decode(x, best_, all_);
      if (!Feasible(g)) return kInf;
      residuals = ResidualsAt(g).delta_e00;
      return RobustMean(residuals, active_->weight, o_.objective, o_.trim_fraction);
    };
    std::vector<double> f_side(nx);  // f(x* + side_i·h_i e_i)
    std::vector<double> side(nx, 1.0);
    for (std::size_t i = 0; i < nx; ++i) {
      std::vector<double> x = x_best_;
      x[i] += hx[i];
      const double fp = f_keep(x, score_plus_[i]);
      x[i] -= 2 * hx[i];
      const double fm = f_keep(x, score_minus_[i]);
      if (std::isfinite(fp) && std::isfinite(fm)) {
        grad_[i] = (fp - fm) / (2 * hx[i]);
        hess_[i * nx + i] = (fp - 2 * best_f_ + fm) / (hx[i] * hx[i]);
        f_side[i] = fp;
        continue;
      }
      score_plus_[i].clear();  // one-sided: no score (Sandwich)
      score_minus_[i].clear();
      side[i] = std::isfinite(fp) ? 1.0 : -1.0;
      const double f1 = side[i] > 0 ? fp : fm;
      x = x_best_;
      x[i] += 2 * side[i] * hx[i];
      const double f2 = f_at(x);
      grad_[i] = side[i] * (-3 * best_f_ + 4 * f1 - f2) / (2 * hx[i]);
      hess_[i * nx + i] = (best_f_ - 2 * f1 + f2) / (hx[i] * hx[i]);
      f_side[i] = f1;
    }
    for (std::size_t i = 0; i < nx; ++i)
      for (std::size_t j = i + 1; j < nx; ++j) {
        std::vector<double> x = x_best_;
        x[i] += side[i] * hx[i];
        x[j] += side[j] * hx[j];
        hess_[i * nx + j] = hess_[j * nx + i] =
            (f_at(x) - f_side[i] - f_side[j] + best_f_) / (side[i] * hx[i] * side[j] * hx[j]);
      }
  }

  // The inverse of the quadratic model's Hessian (row-major), empty unless
  // it is finite and positive definite.
  std::vector<double> InverseHessian() const {
    return InverseSpd(hess_, x_best_.size());
  }

  // The quadratic model's minimum x* − H⁻¹ ∇F in the search coordinates;
  // empty where H is not positive definite.
  std::vector<double> NewtonDelta() const {
    const std::size_t nx = x_best_.size();
    const std::vector<double> inv = InverseHessian();
    if (inv.empty() || !std::all_of(grad_.begin(), grad_.end(), [](double v) { return std::isfinite(v); })) return {};
    std::vector<double> d(nx, 0.0);
    for (std::size_t i = 0; i < nx; ++i)
      for (std::size_t j = 0; j < nx; ++j) d[i] -= inv[i * nx + j] * grad_[j];
    return d;
  }
  // One Newton step from the optimum, taken when F there is lower.
  bool NewtonStep() {
    const std::vector<double> d = NewtonDelta();
    if (d.empty()) return false;
    std::vector<double> x = x_best_;
    for (std::size_t i = 0; i < x.size(); ++i) x[i] += d[i];
    const Globals g = Decode(x, best_, all_);
    if (!Feasible(g)) return false;
    const double f = ObjectiveAt(g);
    if (!(f < best_f_)) return false;
    SetOptimum(g, f);
    ++fit_.newton_steps;
    return true;
  }

  // What NoiseBias and SimulatedBias both need: the frame's noise in every
  // channel, each sampled colour's codes, at least one replicate, a positive
  // definite Hessian and two-sided differences (comparable gradients).
  bool NoiseCanBeSimulated() {
    const std::array<double, 3>& sigma = o_.noise_sigma_dn;
    if (!std::all_of(sigma.begin(), sigma.end(), [](double v) { return v > 0 && std::isfinite(v); }) ||
        o_.noise_bias_replicates < 1 || sample_.max_code <= 0 || sample_.codes.size() != sample_.xyz_image.size())
      return false;
    const std::size_t nx = x_best_.size();
    if (nx == 0 || InverseHessian().empty()) return false;
    for (std::size_t i = 0; i < nx; ++i)
      if (score_plus_[i].empty()) return false;
    return true;
  }

  // The noise bias (joint_fit.h, step 3): per replicate of added noise the
  // gradient's change ∇F₁ − ∇F₀ (bias_gradient_change_), from which
  // BiasStep solves δ₁ = −H⁻¹ (∇F₁ − ∇F₀) once the profiles have said which
  // globals are identifiable.  Nothing (empty) without the noise, the
  // codes, a positive definite Hessian or two-sided differences.
  void NoiseBias() {
    bias_gradient_change_.clear();
    bias_gradient_change2_.clear();
    bias_delta_.clear();
    bias_sd_.clear();
    bias_curvature_.clear();
    if (!(o_.noise_bias_correction || o_.noise_bias_widen) || !NoiseCanBeSimulated()) return;
    const std::array<double, 3>& sigma = o_.noise_sigma_dn;
    const CameraDecoder decoder(o_.camera, sample_.max_code);
    std::mt19937_64 rng(o_.noise_bias_seed);
    std::normal_distribution<double> unit(0.0, 1.0);
    const auto replicates = static_cast<std::size_t>(o_.noise_bias_replicates);
    for (std::size_t r = 0; r < replicates; ++r) {
      // Noise per pixel, not per colour: a colour of weight w (w sampled
      // pixels, in a batch often many) becomes min(w, kMaxNoisyCopies)
      // copies, each with its own draw and an equal share of w; one draw
      // per colour would move all its pixels together and make δ₁ far
      // noisier (measured: 16 merged frames, δ₁'s SD 5 standard errors).
      // The same draws once more on top (variance 2σ² added, nested so
      // that δ₂ − 2δ₁ is not swamped by independent noise).
      FitSample noisy, noisier;
      for (std::size_t c = 0; c < sample_.codes.size(); ++c) {
        const std::array<std::uint16_t, 3>& k = sample_.codes[c];
        const double w = sample_.weight[c];
        const int copies = std::clamp(static_cast<int>(std::lround(w)), 1, kMaxNoisyCopies);
        for (int m = 0; m < copies; ++m) {
          std::array<double, 3> once{}, twice{};
          for (int ch = 0; ch < 3; ++ch) {
            once[ch] = k[ch] + sigma[ch] * unit(rng);
            twice[ch] = once[ch] + sigma[ch] * unit(rng);
          }
          // With a flat field or dark frame the noise is the raw codes' and
          // goes through the colour's own correction.
          if (sample_.corrections.empty()) {
            noisy.xyz_image.push_back(decoder.XyzAt(once[0], once[1], once[2]));
            noisier.xyz_image.push_back(decoder.XyzAt(twice[0], twice[1], twice[2]));
          } else {
            noisy.xyz_image.push_back(decoder.XyzAt(once[0], once[1], once[2], sample_.corrections[c]));
            noisier.xyz_image.push_back(decoder.XyzAt(twice[0], twice[1], twice[2], sample_.corrections[c]));
          }
          noisy.weight.push_back(w / copies);
          noisier.weight.push_back(w / copies);
        }
      }
      std::vector<double> change1 = GradientChangeOn(noisy), change2 = GradientChangeOn(noisier);
      if (change1.empty() || change2.empty()) {
        bias_gradient_change_.clear();
        bias_gradient_change2_.clear();
        return;
      }
      bias_gradient_change_.push_back(std::move(change1));
      bias_gradient_change2_.push_back(std::move(change2));
    }
  }

  // ∇F on `sample` at the optimum less ∇F₀ (central differences of the
  // quadratic model's steps); empty where a difference is not finite.
  std::vector<double> GradientChangeOn(const FitSample& sample) {
    std::vector<double> grad = GradientOn(sample);
    for (std::size_t i = 0; i < grad.size(); ++i) grad[i] -= grad_[i];
    return grad;
  }
  // ∇F on `sample` at the optimum, by the quadratic model's central differences.
  std::vector<double> GradientOn(const FitSample& sample) {
    const std::size_t nx = x_best_.size();
    const PreparedSample prepared = Prepare(sample, table_, o_);
    const PreparedSample* saved = active_;
    active_ = &prepared;
    std::vector<double> grad(nx);
    bool finite = true;
    for (std::size_t i = 0; i < nx && finite; ++i) {
      std::vector<double> x = x_best_;
      x[i] += hx_[i];
      const double fp = ObjectiveAt(Decode(x, best_, all_));
      x[i] -= 2 * hx_[i];
      const double fm = ObjectiveAt(Decode(x, best_, all_));
      grad[i] = (fp - fm) / (2 * hx_[i]);
      finite = std::isfinite(grad[i]);
    }
    active_ = saved;
    if (!finite) return {};
    return grad;
  }

  // δ₁ per replicate, their mean (bias_delta_) and the SD of the mean
  // (bias_sd_), and the mean of δ₂ − 2δ₁ (bias_curvature_: the quadratic
  // SIMEX extrapolant through λ = 0, 1, 2 less the linear one through λ =
  // 0, 1, θ(−1) = θ₀ − 3δ₁ + δ₂ against θ₀ − δ₁; Cook & Stefanski 1994),
  // in the search coordinates, with the coordinates not in
  // `solved` held: δ₁ on the solved block is −(H_SS)⁻¹ (∇F₁ − ∇F₀)_S, 0
  // elsewhere.  A global the data do not identify has no bias to remove (its
  // interval is its identifiability range), and solving for it through a
  // nearly singular H leaks its noise into the others (measured: a frame
  // with 86 % of its pixels saturated and D0 not identifiable had D0's step
  // move α by 1.5 standard errors and θm RMS from 0.085° to 0.122°).
  // Empty when no coordinate is solved or H_SS has no inverse.
  void BiasStep(const std::vector<bool>& solved) {
    bias_delta_.clear();
    bias_sd_.clear();
    bias_curvature_.clear();
    const std::function<std::vector<double>(const std::vector<double>&)> step = SolvedNewtonStep(solved);
    if (bias_gradient_change_.empty() || !step) return;
    std::vector<std::vector<double>> deltas, curvatures;
    for (std::size_t r = 0; r < bias_gradient_change_.size(); ++r) {
      std::vector<double> d1 = step(bias_gradient_change_[r]), d2 = step(bias_gradient_change2_[r]);
      std::vector<double> c(d1.size());
      for (std::size_t i = 0; i < c.size(); ++i) c[i] = d2[i] - 2 * d1[i];
      deltas.push_back(std::move(d1));
      curvatures.push_back(std::move(c));
    }
    MeanAndSdOfMean(deltas, bias_delta_, bias_sd_);
    std::vector<double> curvature_sd;
    MeanAndSdOfMean(curvatures, bias_curvature_, curvature_sd);
  }

  // The Newton step of a gradient change on the `solved` block,
  // −(H_SS)⁻¹ change_S, 0 elsewhere; empty (no function) when no coordinate
  // is solved or H_SS has no inverse.
  std::function<std::vector<double>(const std::vector<double>&)> SolvedNewtonStep(const std::vector<bool>& solved) {
    const std::size_t nx = x_best_.size();
    if (solved.size() != nx) return {};
    std::vector<std::size_t> s;
    for (std::size_t i = 0; i < nx; ++i)
      if (solved[i]) s.push_back(i);
    if (s.empty()) return {};
    const std::size_t ns = s.size();
    std::vector<double> h(ns * ns);
    for (std::size_t a = 0; a < ns; ++a)
      for (std::size_t b = 0; b < ns; ++b) h[a * ns + b] = hess_[s[a] * nx + s[b]];
    std::vector<double> inv = InverseSpd(h, ns);
    if (inv.empty()) return {};
    return [nx, s, inv = std::move(inv)](const std::vector<double>& change) {
      const std::size_t count = s.size();
      std::vector<double> d(nx, 0.0);
      for (std::size_t a = 0; a < count; ++a)
        for (std::size_t b = 0; b < count; ++b) d[s[a]] -= inv[a * count + b] * change[s[b]];
      return d;
    };
  }

  // The fit's bias at its own answer, by simulation (joint_fit.h step 3,
  // "Simulated bias"; the parametric bootstrap's bias estimate, Efron &
  // Tibshirani 1993 §10.2): each sampled colour is replaced by the model's
  // colour that answers it at the optimum (its node's or chord's point),
  // taken back through the camera to its codes, given the frame's noise
  // and rounded to whole codes as the camera's were; the fit on that sample,
  // whose truth is the optimum, moves by one Newton step
  // δ_s = −H⁻¹ (∇F_s − ∇F_m), with ∇F_m the gradient on the model's colours
  // themselves (no noise, no rounding: what the differences alone give at
  // an exact fit).  Per replicate the gradient change (sim_gradient_change_).
  // Nothing without the noise, the codes or a positive definite Hessian, or
  // with the white-balance fit (the colours' gains are fitted); a colour
  // without an answer is left out.
  void SimulatedBias() {
    sim_gradient_change_.clear();
    if (!o_.simulated_bias || o_.noise_bias_correction || !o_.noise_bias_widen || o_.fit_white_balance ||
        !NoiseCanBeSimulated())
      return;
    const std::array<double, 3>& sigma = o_.noise_sigma_dn;
    const std::size_t nx = x_best_.size();
    // The answering colour of every sampled colour at the optimum.
    const std::size_t n = prepared_.xyz.size();
    std::vector<ColumnMatch> match(n);
    source_.SetThickness(best_.p, best_.d0_nm);
    const double gain = best_.gain, cbrt_gain = std::cbrt(gain);
    ColumnColours column;
#pragma omp parallel num_threads(threads_) if (threads_ > 1)
    {
      source_.ColumnAt(best_.alpha, column);
      std::vector<float> q;
#pragma omp for schedule(static)
      for (std::size_t i = 0; i < n; ++i)
        match[i] = BestMatchOverColumn(ScaledXyzToLab(prepared_.xyz[i], gain, cbrt_gain), column,
                                       o_.screen_candidates, true, q);
    }
    const Vec3 white = TableWhite(table_);
    const CameraEncoder encoder(o_.camera);
    const CameraDecoder decoder(o_.camera, sample_.max_code);
    const double max_code = sample_.max_code;
    FitSample model;  // the answering colours as XYZ_image, and their codes before the noise
    std::vector<std::array<double, 3>> code;
    std::vector<std::size_t> origin;
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(match[i].delta_e00)) continue;  // no answer: not simulated
      // Lab of XYZ_model = 100 g · XYZ_image (ScaledXyzToLab), back.
      const Vec3 xyz_model = LabToXyz(match[i].lab, white);
      const Vec3 xyz_image{xyz_model[0] / (100 * gain), xyz_model[1] / (100 * gain), xyz_model[2] / (100 * gain)};
      const Vec3 linear = encoder.Linear(xyz_image);
      std::array<double, 3> k{};
      for (int ch = 0; ch < 3; ++ch) {
        const double v = sample_.corrections.empty() ? encoder.Signal(ch, linear[ch])
                                                     : encoder.Signal(ch, linear[ch], sample_.corrections[i]);
        k[ch] = v * max_code;
      }
      if (!std::all_of(k.begin(), k.end(), [](double v) { return std::isfinite(v); })) return;
      model.xyz_image.push_back(xyz_image);
      model.weight.push_back(sample_.weight[i]);
      code.push_back(k);
      origin.push_back(i);
    }
    const std::vector<double> at_model = GradientOn(model);
    if (at_model.empty()) return;
    std::mt19937_64 rng(o_.noise_bias_seed ^ 0x73696d756c617465ull);
    std::normal_distribution<double> unit(0.0, 1.0);
    for (int r = 0; r < o_.noise_bias_replicates; ++r) {
      FitSample simulated;
      for (std::size_t c = 0; c < code.size(); ++c) {
        const double w = model.weight[c];
        const int copies = std::clamp(static_cast<int>(std::lround(w)), 1, kMaxNoisyCopies);
        for (int m = 0; m < copies; ++m) {
          std::array<double, 3> v{};
          for (int ch = 0; ch < 3; ++ch)
            v[ch] = std::clamp(std::round(code[c][ch] + sigma[ch] * unit(rng)), 0.0, max_code);
          simulated.xyz_image.push_back(sample_.corrections.empty()
                                            ? decoder.XyzAt(v[0], v[1], v[2])
                                            : decoder.XyzAt(v[0], v[1], v[2], sample_.corrections[origin[c]]));
          simulated.weight.push_back(w / copies);
        }
      }
      std::vector<double> change = GradientOn(simulated);
      if (change.empty()) {
        sim_gradient_change_.clear();
        return;
      }
      for (std::size_t i = 0; i < nx; ++i) change[i] -= at_model[i];
      sim_gradient_change_.push_back(std::move(change));
    }
  }

  // Per coordinate, the mean of `draws` and the SD of that mean (0 with one draw).
  static void MeanAndSdOfMean(const std::vector<std::vector<double>>& draws, std::vector<double>& mean,
                              std::vector<double>& sd_of_mean) {
    const std::size_t n = draws.empty() ? 0 : draws.front().size();
    mean.assign(n, 0.0);
    sd_of_mean.assign(n, 0.0);
    const auto r = static_cast<double>(draws.size());
    for (const std::vector<double>& d : draws)
      for (std::size_t i = 0; i < n; ++i) mean[i] += d[i] / r;
    if (draws.size() < 2) return;
    for (const std::vector<double>& d : draws)
      for (std::size_t i = 0; i < n; ++i) sd_of_mean[i] += (d[i] - mean[i]) * (d[i] - mean[i]);
    for (std::size_t i = 0; i < n; ++i) sd_of_mean[i] = std::sqrt(sd_of_mean[i] / (r - 1) / r);
  }

  // The Globals member a profile's parameter name stands for.
  static double Globals::*FieldOf(const std::string& name) {
    if (name == "d0_nm") return &Globals::d0_nm;
    if (name == "roughness") return &Globals::alpha;
    if (name == "gain") return &Globals::gain;
    if (name == "film_index") return &Globals::p;
    if (name == "white_balance_r") return &Globals::wr;
    return &Globals::wb;
  }

  // The correction x* − δ₁ applied to the answer and to every profile's
  // optimum and interval (moved with it, widened on each side in quadrature
  // by the correction's error, below); the optimum's objective becomes F there.
  // Where the corrected point leaves the search box, the bias is reported
  // and nothing moves.
  void ApplyNoiseBias() {
    // Only the identifiable globals are solved for (BiasStep says why).
    std::vector<bool> solved(x_best_.size(), true);
    for (const GlobalProfile& p : fit_.profiles)
      if (!p.identifiable)
        if (const std::optional<std::size_t> j = CarrierIndex(FieldOf(p.parameter))) solved[*j] = false;
    BiasStep(solved);
    if (bias_delta_.empty()) return;
    std::vector<double> x = x_best_;
    for (std::size_t i = 0; i < x.size(); ++i) x[i] -= bias_delta_[i];
    const Globals before = best_, after = Decode(x, best_, all_);
    const bool move = Feasible(after);
    const double z = IntervalZ(o_.interval_level);
    for (GlobalProfile& p : fit_.profiles) {
      double Globals::*field = FieldOf(p.parameter);
      const std::optional<std::size_t> j = CarrierIndex(field);
      if (!j || !solved[*j]) continue;
      const bool log_axis = field == &Globals::gain || field == &Globals::wr || field == &Globals::wb;
      p.noise_bias = before.*field - after.*field;
      p.noise_bias_sd = InGlobalUnit(field, bias_sd_[*j]);
      p.noise_bias_nonlinearity = InGlobalUnit(field, std::abs(bias_curvature_[*j]));
      const double half_width = 0.5 * (p.hi - p.lo);
      if (std::abs(p.noise_bias) > o_.noise_bias_identifiable_ratio * half_width) p.identifiable = false;
      if (!move) continue;
      // The correction's own error: its noise (z·SD of the mean) and, in
      // quadrature, how far the linear extrapolant is from the quadratic
      // one (measured: a peaked frame at α 12, where doubling and tripling
      // the noise variance moved α in opposite directions, had the linear
      // correction of 1.1 standard errors move α away from the truth).
      const double widen = std::hypot(z * p.noise_bias_sd, p.noise_bias_nonlinearity);
      const auto shifted = [&](double v) { return log_axis ? v * (after.*field / before.*field) : v + (after.*field - before.*field); };
      const double best = after.*field, lo = shifted(p.lo), hi = shifted(p.hi);
      const double corrected_lo = best - std::hypot(best - lo, widen), corrected_hi = best + std::hypot(hi - best, widen);
      if (!o_.noise_bias_correction) {  // widen: the hull, the optimum where it is
        p.lo = std::min(p.lo, corrected_lo);
        p.hi = std::max(p.hi, corrected_hi);
        p.noise_bias_widened = true;
        continue;
      }
      // The corrected value carries the correction's error (the batch's
      // homogeneity test adds it to each frame's variance); a widened one
      // keeps the uncorrected value, whose noise bias frames of one camera
      // share.
      p.noise_bias_error = widen / z;
      p.lo = corrected_lo;
      p.hi = corrected_hi;
      p.best = best;
      p.noise_bias_corrected = true;
    }
    if (!move || !o_.noise_bias_correction) return;
    fit_.objective_uncorrected = best_f_;
    const bool d0_edge = fit_.d0_at_edge, alpha_edge = fit_.roughness_at_edge, film_bound = fit_.film_at_bound,
               wb_bound = fit_.white_balance_at_bound;
    SetOptimum(after, ObjectiveAt(after));
    fit_.d0_at_edge = fit_.d0_at_edge || d0_edge;
    fit_.roughness_at_edge = fit_.roughness_at_edge || alpha_edge;
    fit_.film_at_bound = fit_.film_at_bound || film_bound;
    fit_.white_balance_at_bound = fit_.white_balance_at_bound || wb_bound;
  }

  // Every profile's interval as it stands (before the biases widen it),
  // also recorded in each profile (statistical_lo, statistical_hi).
  std::vector<std::pair<double, double>> RecordStatisticalIntervals() {
    std::vector<std::pair<double, double>> v;
    for (GlobalProfile& p : fit_.profiles) {
      p.statistical_lo = p.lo;
      p.statistical_hi = p.hi;
      v.emplace_back(p.lo, p.hi);
    }
    return v;
  }

  // The simulated bias (SimulatedBias; joint_fit.h step 3): per identifiable
  // global its mean δ_s over the replicates and that mean's SD; the interval
  // becomes the hull of the statistical one (`statistical`, per profile) and
  // of that one moved by −δ_s and widened in quadrature by z · SD.  It
  // stands in for SIMEX's hull (--noise-bias widen), which it replaces: it
  // estimates the same noise bias and the rounding's, and where the two
  // differ it agreed with the errors and SIMEX did not (8-bit frames at
  // 0.5–1 DN; with both hulls α's intervals were wider than its errors
  // warrant: median |error| / half-width 0.25, 0.27 with this one alone,
  // scripts/interval_coverage).  The optimum does not move.
  void ApplySimulatedBias(const std::vector<std::pair<double, double>>& statistical) {
    if (sim_gradient_change_.empty() || statistical.size() != fit_.profiles.size()) return;
    std::vector<bool> solved(x_best_.size(), true);
    for (const GlobalProfile& p : fit_.profiles)
      if (!p.identifiable)
        if (const std::optional<std::size_t> j = CarrierIndex(FieldOf(p.parameter))) solved[*j] = false;
    const std::function<std::vector<double>(const std::vector<double>&)> step = SolvedNewtonStep(solved);
    if (!step) return;
    std::vector<std::vector<double>> deltas;
    for (const std::vector<double>& change : sim_gradient_change_) deltas.push_back(step(change));
    std::vector<double> mean, sd;
    MeanAndSdOfMean(deltas, mean, sd);
    const double z = IntervalZ(o_.interval_level);
    for (std::size_t k = 0; k < fit_.profiles.size(); ++k) {
      GlobalProfile& p = fit_.profiles[k];
      double Globals::*field = FieldOf(p.parameter);
      const std::optional<std::size_t> j = CarrierIndex(field);
      if (!j || !solved[*j] || p.interval_is_identifiability_range) continue;
      const bool log_axis = field == &Globals::gain || field == &Globals::wr || field == &Globals::wb;
      const double best = p.best, moved = log_axis ? best * std::exp(-mean[*j]) : best - mean[*j];
      p.simulated_bias = best - moved;
      p.simulated_bias_sd = InGlobalUnit(field, sd[*j]);
      const double widen = z * p.simulated_bias_sd;
      const auto [lo, hi] = statistical[k];
      p.lo = std::min(lo, moved - std::hypot(best - lo, widen));
      p.hi = std::max(hi, moved + std::hypot(hi - best, widen));
      p.simulated_bias_widened = true;
      p.noise_bias_widened = false;  // SIMEX's hull replaced (above)
    }
  }

  // The search coordinates' names (JointFit::covariance_coordinates).
  std::vector<std::string> CoordinateNames() const {
    std::vector<std::string> n;
    if (all_.film) n.emplace_back("film_parameter");
    if (all_.d0) n.emplace_back(all_.film ? "optical_thickness_nm" : "d0_nm");
    if (all_.alpha) n.emplace_back("roughness");
    if (all_.gain) n.emplace_back("log_gain");
    if (all_.wr) n.emplace_back("log_white_balance_r");
    if (all_.wb) n.emplace_back("log_white_balance_b");
    return n;
  }

  // A search coordinate's standard deviation (or any spread) in the global's
  // own unit at the optimum: the gains from log g by g·σ; D0 from T = n·D0
  // by σ/n (p held, to first order).
  double InGlobalUnit(double Globals::*field, double spread) {
    if (field == &Globals::gain) return best_.gain * spread;
    if (field == &Globals::wr) return best_.wr * spread;
    if (field == &Globals::wb) return best_.wb * spread;
    if (field == &Globals::d0_nm && all_.film) return spread / source_.FilmIndex550(best_.p);
    return spread;
  }
  // The search coordinate that carries a global (D0's is T with the film index).
  std::optional<std::size_t> CarrierIndex(double Globals::*field) const {
    if (field == &Globals::d0_nm && all_.film && all_.d0) return 1;
    return SearchIndex(field);
  }

  // Step 3's sandwich (joint_fit.h): per-pixel scores from QuadraticModel's
  // central differences of the (capped) residuals, their tile-clustered
  // covariance V of the mean score, Cov = H⁻¹ V H⁻¹; per profile its
  // standard error and the effective pixels of the score along its
  // direction H⁻¹ e_j.  Nothing where a coordinate's difference was
  // one-sided or the Hessian is not positive definite.
  void Sandwich(double cap, const std::vector<ProfileAxis>& axes) {
    const std::size_t nx = x_best_.size(), nc = sample_.weight.size();
    fit_.covariance_coordinates = CoordinateNames();
    fit_.covariance.clear();
    const std::vector<double> inv = InverseHessian();
    if (inv.empty()) return;
    for (std::size_t i = 0; i < nx; ++i)
      if (score_plus_[i].size() != nc || score_minus_[i].size() != nc) return;
    // Scores along each coordinate, then along each column of H⁻¹.
    std::vector<std::vector<double>> score(nx, std::vector<double>(nc));
    for (std::size_t i = 0; i < nx; ++i)
      for (std::size_t c = 0; c < nc; ++c) {
        const double d = std::min(score_plus_[i][c], cap) - std::min(score_minus_[i][c], cap);
        score[i][c] = std::isfinite(d) ? d / (2 * hx_[i]) : 0.0;
      }
    // V_ij = Cov(mean s_i, mean s_j), clustered, by polarisation of the
    // variances of sums of scores (WeightedMeanAndSe on s_i + s_j).
    const auto se_of = [&](const std::vector<double>& v, bool clustered) {
      if (clustered) return WeightedMeanAndSe(v, sample_).se;
      FitSample flat;
      flat.weight = sample_.weight;
      return WeightedMeanAndSe(v, flat).se;
    };
    std::vector<double> var(nx * nx);
    for (std::size_t i = 0; i < nx; ++i) {
      const double si = se_of(score[i], true);
      var[i * nx + i] = si * si;
    }
    for (std::size_t i = 0; i < nx; ++i)
      for (std::size_t j = i + 1; j < nx; ++j) {
        std::vector<double> sum(nc);
        for (std::size_t c = 0; c < nc; ++c) sum[c] = score[i][c] + score[j][c];
        const double ss = se_of(sum, true);
        var[i * nx + j] = var[j * nx + i] = 0.5 * (ss * ss - var[i * nx + i] - var[j * nx + j]);
      }
    std::vector<double> cov(nx * nx, 0.0);
    for (std::size_t i = 0; i < nx; ++i)
      for (std::size_t j = 0; j < nx; ++j) {
        double v = 0;
        for (std::size_t a = 0; a < nx; ++a)
          for (std::size_t b = 0; b < nx; ++b) v += inv[i * nx + a] * var[a * nx + b] * inv[b * nx + j];
        cov[i * nx + j] = v;
      }
    for (std::size_t i = 0; i < nx; ++i)  // symmetric to the last bit (the products round apart)
      for (std::size_t j = i + 1; j < nx; ++j) cov[i * nx + j] = cov[j * nx + i] = 0.5 * (cov[i * nx + j] + cov[j * nx + i]);
    fit_.covariance = cov;
    for (const ProfileAxis& a : axes) {
      const std::optional<std::size_t> j = CarrierIndex(a.field);
      if (!j) continue;
      GlobalProfile* prof = ProfileNamed(a.name);
      if (!prof) continue;
      prof->standard_error = InGlobalUnit(a.field, std::sqrt(std::max(0.0, cov[*j * nx + *j])));
      std::vector<double> along(nc, 0.0);
      for (std::size_t i = 0; i < nx; ++i)
        for (std::size_t c = 0; c < nc; ++c) along[c] += inv[i * nx + *j] * score[i][c];
      const double clustered = se_of(along, true), independent = se_of(along, false);
      if (clustered > 0) prof->effective_pixels = fit_.sampled_pixels * (independent * independent) / (clustered * clustered);
    }
  }

  GlobalProfile* ProfileNamed(const std::string& name) {
    for (GlobalProfile& p : fit_.profiles)
      if (p.parameter == name) return &p;
    return nullptr;
  }

  // Step 3's resolution (joint_fit.h): the gradient of F on a θm column with
  // every interval halved, by the same central differences as the model's;
  // δ = −H⁻¹ (∇F_fine − ∇F); resolution = kThetaColumnBiasPerStep · |δ| per global.
  void Resolution(const std::vector<ProfileAxis>& axes) {
    const std::size_t nx = x_best_.size();
    const std::vector<double> inv = InverseHessian();
    const std::vector<double>& theta = ax_.theta_m_deg;
    if (theta.size() < 2) return;
    for (std::size_t i = 0; i < nx; ++i)
      if (inv.empty() && !(hess_[i * nx + i] > 0)) return;
    for (std::size_t i = 0; i < nx; ++i)
      if (score_plus_[i].empty()) return;  // one-sided: the gradient is not comparable
    fine_theta_.clear();
    for (std::size_t it = 0; it < theta.size(); ++it) {
      if (it > 0) fine_theta_.push_back(0.5 * (theta[it - 1] + theta[it]));
      fine_theta_.push_back(theta[it]);
    }
    ColumnSource fine(source_.base(), source_.cie(), fine_theta_, film_model_, o_.min_lightness);
    std::vector<double> grad_fine(nx);
    for (std::size_t i = 0; i < nx; ++i) {
      std::vector<double> x = x_best_;
      x[i] += hx_[i];
      const double fp = RobustMean(ResidualsWith(fine, Decode(x, best_, all_)).delta_e00, active_->weight,
                                   o_.objective, o_.trim_fraction);
      x[i] -= 2 * hx_[i];
      const double fm = RobustMean(ResidualsWith(fine, Decode(x, best_, all_)).delta_e00, active_->weight,
                                   o_.objective, o_.trim_fraction);
      grad_fine[i] = (fp - fm) / (2 * hx_[i]);
    }
    // The shift one Newton step predicts, −H⁻¹(∇F_fine − ∇F); where H has no
    // inverse, its diagonal alone (each coordinate's own curvature).
    std::vector<double> step(nx, 0.0);
    for (std::size_t j = 0; j < nx; ++j)
      for (std::size_t i = 0; i < nx; ++i)
        step[j] -= (inv.empty() ? (i == j ? 1.0 / hess_[j * nx + j] : 0.0) : inv[j * nx + i]) *
                   (grad_fine[i] - grad_[i]);
    // The convergence left: the Newton step the model would still take.
    const std::vector<double> remaining = NewtonDelta();
    for (const ProfileAxis& a : axes) {
      const std::optional<std::size_t> j = CarrierIndex(a.field);
      if (!j) continue;
      GlobalProfile* prof = ProfileNamed(a.name);
      if (!prof) continue;
      const double delta = step[*j];
      const double convergence = remaining.empty() ? 0.0 : std::abs(remaining[*j]);
      prof->resolution_theta_column = InGlobalUnit(a.field, kThetaColumnBiasPerStep * std::abs(delta));
      prof->resolution_convergence = InGlobalUnit(a.field, convergence);
      prof->resolution = prof->resolution_theta_column + prof->resolution_convergence;
    }
  }

  // The quadratic model's rise gᵀd + ½ dᵀHd at search point x (d = x − x*).
  double ModelRise(const std::vector<double>& x) const {
    std::vector<double> d(x.size());
    double linear = 0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      d[i] = x[i] - x_best_[i];
      linear += grad_[i] * d[i];
    }
    return linear + 0.5 * Quad(d, d);
  }

  // uᵀ H w with the model's Hessian.
  double Quad(const std::vector<double>& u, const std::vector<double>& w) const {
    const std::size_t nx = x_best_.size();
    double sum = 0;
    for (std::size_t i = 0; i < nx; ++i)
      for (std::size_t j = 0; j < nx; ++j) sum += u[i] * hess_[i * nx + j] * w[j];
    return sum;
  }

  // The index of a global among the search coordinates; none for D0 with the
  // film index (its coordinate there is T = n(p)·D0).
  std::optional<std::size_t> SearchIndex(double Globals::*field) const {
    std::size_t j = 0;
    if (all_.film && field == &Globals::p) return j;
    j += all_.film;
    if (all_.d0 && field == &Globals::d0_nm) return all_.film ? std::nullopt : std::optional<std::size_t>(j);
    j += all_.d0;
    if (all_.alpha && field == &Globals::alpha) return j;
    j += all_.alpha;
    if (all_.gain && field == &Globals::gain) return j;
    j += all_.gain;
    if (all_.wr && field == &Globals::wr) return j;
    j += all_.wr;
    if (all_.wb && field == &Globals::wb) return j;
    return std::nullopt;
  }

  // The held global as a constraint on the search step d: d = A y + Δ·b
  // with y the free directions.  A held search coordinate jc: A = the
  // other unit vectors, b = e_jc.  D0 with the film index (search
  // coordinates p and T = n(p)·D0): T − T* ≈ n*·ΔD0 + D0*·n′(p*)·Δp to first
  // order, so p's direction carries c = D0*·n′ on T and b = n*·e_T.  The
  // model's minimum: (AᵀHA) y = −Aᵀ(g + H b Δ).
  ProfileConstraint Constraint(const ProfileAxis& a) {
    const std::size_t nx = x_best_.size();
    ProfileConstraint k;
    k.b.assign(nx, 0.0);
    const std::optional<std::size_t> jc = SearchIndex(a.field);
    const bool d0_with_film = a.field == &Globals::d0_nm && all_.film;
    if (jc) {
      k.b[*jc] = 1;
      for (std::size_t j = 0; j < nx; ++j)
        if (j != *jc) {
          k.A.emplace_back(nx, 0.0);
          k.A.back()[j] = 1;
        }
    } else if (d0_with_film) {
      const std::size_t jp = 0, jt = 1;  // the search order: p, T, α, log g, log w_R, log w_B
      const double h = 1e-4, n_star = source_.FilmIndex550(best_.p);
      const double dn_dp = (source_.FilmIndex550(best_.p + h) - source_.FilmIndex550(best_.p - h)) / (2 * h);
      k.b[jt] = n_star;
      k.A.emplace_back(nx, 0.0);
      k.A.back()[jp] = 1;
      k.A.back()[jt] = best_.d0_nm * dn_dp;
      for (std::size_t j = 2; j < nx; ++j) {
        k.A.emplace_back(nx, 0.0);
        k.A.back()[j] = 1;
      }
    }
    const std::size_t ny = k.A.size();
    k.aha.resize(ny * ny);
    for (std::size_t r = 0; r < ny; ++r)
      for (std::size_t c = 0; c < ny; ++c) k.aha[r * ny + c] = Quad(k.A[r], k.A[c]);
    // (Not where a difference step left the box on both sides.)
    const bool finite_model = std::all_of(hess_.begin(), hess_.end(), [](double v) { return std::isfinite(v); }) &&
                              std::all_of(grad_.begin(), grad_.end(), [](double v) { return std::isfinite(v); });
    k.quadratic = (jc || d0_with_film) && finite_model && CholeskyInPlace(k.aha, ny);
    return k;
  }

  // The profile at held value v: the other fitted globals predicted by the
  // quadratic model (or re-optimised), warm-started from `warm`, which
  // becomes this point's globals.
  ProfilePoint EvaluateProfilePoint(const ProfileAxis& a, const ProfileConstraint& k, double held_best, double v,
                                    Globals& warm, bool beyond_grid, const SampleResiduals& at_best, double cap,
                                    const Globals* continuation = nullptr) {
    const std::size_t nx = x_best_.size(), ny = k.A.size();
    std::optional<double> predicted_rise;  // the quadratic model's F − F* at the predicted point
    Globals held = warm;
    held.*a.field = v;
    Globals g = held;
    if (k.quadratic) {
      const double delta = (a.log ? std::log(v) : v) - held_best;
      std::vector<double> rhs(ny);
      for (std::size_t r = 0; r < ny; ++r) {
        double gr = 0;
        for (std::size_t i = 0; i < nx; ++i) gr += k.A[r][i] * grad_[i];
        rhs[r] = -(gr + Quad(k.A[r], k.b) * delta);
      }
      CholeskySolve(k.aha, ny, rhs);
      std::vector<double> x = x_best_;
      for (std::size_t i = 0; i < nx; ++i) {
        x[i] += k.b[i] * delta;
        for (std::size_t r = 0; r < ny; ++r) x[i] += k.A[r][i] * rhs[r];
      }
      g = Decode(x, best_, all_);
      g.*a.field = v;  // exactly the profile's value
      if (!Feasible(g)) g = held;
      if (beyond_grid && fitted_.Count() > 0) g = LocalSearch(g, g, 0.25, 15, 5.0).first;
      predicted_rise = ModelRise(x);
    } else if (fitted_.Count() > 0) {
      g = LocalSearch(held, held, 0.5, fitted_.Count() >= 3 ? 40 : 60, 5.0).first;
    }
    SampleResiduals r = ResidualsAt(g);
    double f = RobustMean(r.delta_e00, sample_.weight, o_.objective, o_.trim_fraction);
    // The quadratic model can be far from F in a curved or flat-bottomed
    // valley (one-sided facets, D0 3 nm from the table's start, 86 % of the
    // pixels saturated: D0's profile flat over 102–111 nm while the model's
    // curvature is that of the optimum): its prediction of the others is then
    // poor, F there overstates the profile and the interval comes out too
    // narrow — overconfident, the one error an interval must not make.  Where
    // F rose by more than kModelRiseFactor × the model's prediction (and by
    // more than half the identifiability level), the point is re-optimised
    // by a short Nelder–Mead from the prediction.
    if (predicted_rise && !beyond_grid && fitted_.Count() > 0 &&
        f - best_f_ > kModelRiseFactor * std::max(0.0, *predicted_rise) + 0.5 * o_.identifiable_de) {
      // On the local step's subsample (a quarter of the cost on 4 k
      // colours), then evaluated once on the whole sample: any point's F
      // bounds the profile from above, so the subsample cannot make the
      // interval narrower than the model's prediction did.
      PolishProfilePoint(Globals(g), 0.25, 20, g, r, f);
    }
    // With the white balance the valley can curve through the five or six
    // globals (a narrow range of colours: D0, g and the two gains trade along
    // a curve), where the quadratic model's prediction, linear in the held
    // value, leaves it and F overstates the profile — an interval too
    // narrow, around a wrong optimum (measured without this step: peaked
    // facets at D0 126 nm, w_R 1.117 in [1.107, 1.126] for 1.08, whose
    // objective was lower than the optimum's).  So every point is also
    // re-optimised by a short Nelder–Mead from the continuation of the
    // profile's path (the last two points extrapolated), on the subsample and
    // then evaluated on the whole sample; the lower F is kept (either bounds
    // the profile from above).
    if (continuation && fitted_.Count() > 0 && Feasible(*continuation)) {
      // The start's simplex at half the local search's steps: the valley
      // moves by up to a coarse cell between the profile's outer points,
      // which a quarter (the polish's) did not follow in 40 evaluations
      // (measured: the 128² frame of test_validation's
      // WhiteBalanceOfANarrowColourRange..., w_R's interval [1.087, 1.151]
      // without the truth 1.08, whose objective was within 3e-5 of the
      // optimum's; [1.053, 1.136] at a half).
      PolishProfilePoint(*continuation, 0.5, kContinuationEvaluations, g, r, f);
    }
    warm = g;
    if (f < better_f_) {
      better_ = g;
      better_f_ = f;
    }
    ProfilePoint pt{v, f, PairedDifference(r.delta_e00, at_best.delta_e00, sample_, cap)};
    pt.stats.mean = f - best_f_;  // the objective's own difference (trimmed or mean)
    pt.others_at_bound = OthersAtBound(g, a.field);
    return pt;
  }

  // Whether a fitted global other than `held` lies at its search box's bound
  // (within 1 % of a coarse cell, the edge flags' rule).
  bool OthersAtBound(const Globals& g, double Globals::*held) const {
    const auto near = [](double v, double bound, double scale) { return std::abs(v - bound) <= 0.01 * scale; };
    if (fitted_.d0 && held != &Globals::d0_nm && ax_.nD0() > 1 &&
        (near(g.d0_nm, d0_lo_, d0_cell_) || near(g.d0_nm, d0_hi_, d0_cell_)))
      return true;
    if (fitted_.alpha && held != &Globals::alpha && ax_.nAlpha() > 1 &&
        (near(g.alpha, a_lo_, a_cell_) || near(g.alpha, a_hi_, a_cell_)))
      return true;
    return fitted_.gain && held != &Globals::gain && (g.gain < 1.01 * kGainSearchLo || g.gain > 0.99 * kGainSearchHi);
  }

  // A profile point re-optimised from `start` by a short Nelder–Mead on the
  // local step's subsample (simplex `scale`, at most `evaluations`), then
  // evaluated once on the whole sample and kept in (g, r, f) when lower:
  // any point's F bounds the profile from above, so the subsample cannot
  // make an interval narrower than it was.
  void PolishProfilePoint(const Globals& start, double scale, int evaluations, Globals& g, SampleResiduals& r,
                          double& f) {
    active_ = &subsample_;
    const Globals polished = LocalSearch(start, start, scale, evaluations, 5.0).first;
    active_ = &prepared_;
    SampleResiduals rp = ResidualsAt(polished);
    const double fp = RobustMean(rp.delta_e00, sample_.weight, o_.objective, o_.trim_fraction);
    ++fit_.profile_polished_points;
    if (fp < f) {
      g = polished;
      r = std::move(rp);
      f = fp;
    }
  }

  // One global's profile: the objective with the other fitted globals
  // re-optimised (fitted_ without it) at each value, and its interval.
  GlobalProfile Profile(const ProfileAxis& a, const SampleResiduals& at_best, double cap) {
    GlobalProfile prof;
    prof.parameter = a.name;
    prof.best = best_.*a.field;
    const Coordinates saved = fitted_;
    if (a.field == &Globals::d0_nm) fitted_.d0 = false;
    if (a.field == &Globals::alpha) fitted_.alpha = false;
    if (a.field == &Globals::gain) fitted_.gain = false;
    if (a.field == &Globals::p) fitted_.film = false;
    if (a.field == &Globals::wr) fitted_.wr = false;
    if (a.field == &Globals::wb) fitted_.wb = false;
    const ProfileConstraint k = Constraint(a);
    const double held_best = a.log ? std::log(prof.best) : prof.best;
    const int half = o_.profile_points / 2;
    std::vector<ProfilePoint> lower, upper;  // outward from the optimum
    const auto value_at = [&](double step) {
      const double v = a.log ? prof.best * std::exp(a.step * step) : prof.best + a.step * step;
      return std::clamp(v, a.lo, a.hi);
    };
    // Extended until both the interval and the identifiability range close.
    const auto closed = [&](const ProfilePoint& pt) {
      return pt.stats.mean > std::max(IntervalLevelAt(pt.stats), o_.identifiable_de);
    };
    const auto held = [&](double v) { return a.log ? std::log(v) : v; };
    for (int side : {-1, 1}) {
      std::vector<ProfilePoint>& pts = side < 0 ? lower : upper;
      Globals warm = best_, before = best_;  // the last two points' globals
      double last = prof.best, before_last = prof.best;
      // The grid of profile_points, then up to 4 points at doubling
      // distances while the interval is still open on this side.
      const auto add = [&](double step) {
        const double v = value_at(side * step);
        if (v == last) return false;  // at the bound
        // With the white balance, the continuation's start: the last two
        // points' globals extrapolated linearly in the held value (search
        // coordinates), the last point's for the first.
        std::optional<Globals> continuation;
        if (o_.fit_white_balance) {
          continuation = warm;
          if (before_last != last) {
            const std::vector<double> x1 = Encode(warm, all_), x0 = Encode(before, all_);
            const double t = (held(v) - held(last)) / (held(last) - held(before_last));
            std::vector<double> x(x1.size());
            for (std::size_t i = 0; i < x.size(); ++i) x[i] = x1[i] + t * (x1[i] - x0[i]);
            const Globals extrapolated = Decode(x, warm, all_);
            if (Feasible(extrapolated)) continuation = extrapolated;
          }
          continuation.value().*a.field = v;
        }
        const Globals previous = warm;
        pts.push_back(EvaluateProfilePoint(a, k, held_best, v, warm, step > half, at_best, cap,
                                           continuation ? &*continuation : nullptr));
        before = previous;
        before_last = last;
        last = v;
        return true;
      };
      bool more = true;
      for (int step = 1; step <= half && more; ++step) more = add(step);
      double step = half;
      for (int ext = 0; ext < 4 && more && !closed(pts.back()); ++ext) more = add(step *= 2);
    }
    fitted_ = saved;
    AssembleProfile(a, lower, upper, prof);
    return prof;
  }

  // The rise a profile point may have and stay inside the interval:
  // (z/2)·SE of its paired difference (joint_fit.h, step 3), or the
  // optional floor.
  double IntervalLevelAt(const PairedStats& stats) const {
    return std::max(0.5 * IntervalZ(o_.interval_level) * stats.se, o_.interval_min_de);
  }

  // The profile's points ascending and its interval: the bound on each side
  // where r = mean / IntervalLevelAt, which rises from 0 at the optimum
  // (mean ∝ Δ², SE ∝ |Δ| there), crosses 1, interpolated linearly.
  void AssembleProfile(const ProfileAxis& a, const std::vector<ProfilePoint>& lower,
                       const std::vector<ProfilePoint>& upper, GlobalProfile& prof) const {
    for (auto it = lower.rbegin(); it != lower.rend(); ++it) {
      prof.value.push_back(it->value);
      prof.objective.push_back(it->objective);
      prof.delta_mean.push_back(it->stats.mean);
      prof.delta_se.push_back(it->stats.se);
    }
    prof.value.push_back(prof.best);
    prof.objective.push_back(best_f_);
    prof.delta_mean.push_back(0);
    prof.delta_se.push_back(0);
    for (const ProfilePoint& pt : upper) {
      prof.value.push_back(pt.value);
      prof.objective.push_back(pt.objective);
      prof.delta_mean.push_back(pt.stats.mean);
      prof.delta_se.push_back(pt.stats.se);
    }
    const auto bound = [&](const std::vector<ProfilePoint>& pts, bool& open, bool systematic) {
      double prev_v = prof.best, prev_r = 0;
      for (const ProfilePoint& pt : pts) {
        const double level = systematic ? o_.identifiable_de : IntervalLevelAt(pt.stats);
        const double r = level > 0 ? pt.stats.mean / level : (pt.stats.mean > 0 ? kInf : 0.0);
        // A rise where another global is held at a table's edge tells
        // nothing of this one: its identifiability range stays open there
        // (an all-flat frame: D0 at the table's start, α's profile rose only
        // because D0 could not follow it further down).
        if (systematic && r > 1 && pt.others_at_bound) {
          open = true;
          return pt.value;
        }
        if (r > 1) {
          open = false;
          return std::isinf(r) ? prev_v : prev_v + (pt.value - prev_v) * (1 - prev_r) / (r - prev_r);
        }
        prev_v = pt.value;
        prev_r = std::max(0.0, r);
      }
      open = true;
      return prev_v;
    };
    prof.lo = bound(lower, prof.lo_open, false);
    prof.hi = bound(upper, prof.hi_open, false);
    bool& sys_lo_open = prof.identifiable_lo_open;
    bool& sys_hi_open = prof.identifiable_hi_open;
    prof.identifiable_lo = bound(lower, sys_lo_open, true);
    prof.identifiable_hi = bound(upper, sys_hi_open, true);
    // Not identifiable: the identifiability range (rise ≤ identifiable_de)
    // open on both sides, or open on a side short of the axis' end (the
    // profile ran out of points before the values could be told apart).
    // Open only at an axis end is the edge flag's case.
    const bool lo_short = sys_lo_open && prof.identifiable_lo > a.lo + 1e-9 * std::max(1.0, std::abs(a.lo));
    const bool hi_short = sys_hi_open && prof.identifiable_hi < a.hi - 1e-9 * std::max(1.0, std::abs(a.hi));
    prof.identifiable = !(sys_lo_open && sys_hi_open) && !lo_short && !hi_short;
  }

  const Table& table_;
  const TableAxes& ax_;
  const FitSample& sample_;
  const JointFitOptions& o_;
  const int threads_;
  JointFit fit_;
  const PreparedSample prepared_, coarse_prepared_;
  PreparedSample subsample_;
  const PreparedSample* active_ = nullptr;  // the sample the objective is evaluated on
  std::vector<std::size_t> cd0_, ca_;       // the coarse grid's D0 and α indices
  std::vector<double> coarse_wr_, coarse_wb_;  // per coarse cell: the white-balance gains of its objective
  Coordinates fitted_, all_;                // all_: the fitted coordinates of step 2, fixed in step 3
  const std::optional<FilmIndexModel> film_model_;
  ColumnSource source_;
  double d0_lo_ = 0, d0_hi_ = 0, a_lo_ = 0, a_hi_ = 0, p_lo_ = 0, p_hi_ = 0;  // the search box
  double w_lo_ = 1, w_hi_ = 1;                                                // of w_R and w_B
  double d0_cell_ = 1, a_cell_ = 1;                                           // the coarse cells' sizes
  Globals fixed_, best_;
  double best_f_ = kInf;
  Globals better_;  // the lowest profile point (step 3), a restart when below the optimum
  double better_f_ = kInf;
  // How far below the optimum a profile point must be to restart: a tenth of
  // the identifiability level (identifiable_de, 0.005 ΔE00: a difference
  // below the model's own systematic effects), at least this.  At the local
  // search's own f tolerance (1e-5) two of three well-identified scenes
  // restarted for nothing; the flat valley that needed it was 1e-3 lower.
  static constexpr double kMinProfileImprovement = 1e-4;
  static constexpr int kMaxNoisyCopies = 16;  // NoiseBias: noisy copies of one colour at most
  static constexpr int kNewtonSteps = 2;
  // The θm column's bias per predicted shift of a column twice as fine
  // (Resolution).  Richardson's 4/3 for an O(h²) chord error, doubled: on
  // a noise-free 16-bit frame the one-step prediction was half the shift
  // that a table with every θm interval halved gave (g: 4.8e-6 for 9.3e-6),
  // since each pixel's distance is a cone at the differences' steps there,
  // not a parabola; with 4/3 alone interval ⊕ resolution held g's truth on
  // 53–55 % of 16-bit frames, with 8/3 on 85–90 % (scripts/interval_coverage).
  static constexpr double kThetaColumnBiasPerStep = 8.0 / 3.0;
  static constexpr int kNearEvaluations = 60;  // RunFrom: Nelder–Mead evaluations on the subsample (half on the whole)  // Profiles: Newton steps on the quadratic model before the profiles
  static constexpr double kModelRiseFactor = 2.0;  // F's rise beyond this × the model's: polish (EvaluateProfilePoint)
  static constexpr int kContinuationEvaluations = 40;  // per profile point with the white balance (EvaluateProfilePoint)
  // Step 3's quadratic model at the optimum: x*, ∇F, H (row-major nx × nx).
  std::vector<double> x_best_, grad_, hess_;
  // Its difference steps and the per-pixel residuals at x* ± h_i e_i (empty
  // where the difference was one-sided): the scores of Sandwich.
  std::vector<double> hx_;
  std::vector<std::vector<double>> score_plus_, score_minus_;
  std::vector<double> fine_theta_;  // Resolution's θm axis (a ColumnSource keeps a reference)
  // NoiseBias: ∇F₁ − ∇F₀ and ∇F₂ − ∇F₀ per replicate (noise variance σ², 2σ² added).
  std::vector<std::vector<double>> bias_gradient_change_, bias_gradient_change2_;
  std::vector<std::vector<double>> sim_gradient_change_;  // SimulatedBias: per replicate ∇F_s − ∇F_m
  std::vector<double> bias_delta_, bias_sd_;  // BiasStep: δ₁ and the SD of its mean, search coordinates
  std::vector<double> bias_curvature_;         // BiasStep: the mean of δ₂ − 2δ₁, search coordinates
};

// The colours the model at `fit`'s globals puts near a clip
// (clip_censoring.h), when the options ask for it.
ClipCensoring CensorAtFit(const Table& table, const FacetFilmModel& model, const CieData& cie,
                          const FitSample& sample, const JointFit& fit, const JointFitOptions& o) {
  if (!o.censor_near_clipping) {
    ClipCensoring none;
    none.censored.assign(sample.xyz_image.size(), 0);
    return none;
  }
  const Table column = JointFitColumn(model, cie, fit, table.axes.theta_m_deg, o.min_lightness);
  const Vec3 white{table.white_xyz[0], table.white_xyz[1], table.white_xyz[2]};
  const ClipModel at{fit.gain, fit.white_balance_fitted ? fit.white_balance : Vec3{1.0, 1.0, 1.0}};
  return CensorNearClipping(sample, TableColumnColours(column, 0, 0).lab, white, at, o.camera, o.noise_sigma_dn,
                            o.clip_margin_sigmas);
}

// `fit` with the record of the colours left out near a clip.
JointFit WithClipCensoring(JointFit fit, const ClipCensoring& c, const JointFitOptions& o) {
  fit.clip_censoring.applied = o.censor_near_clipping;
  fit.clip_censoring.colours = c.colours;
  fit.clip_censoring.pixels = c.pixels;
  fit.clip_censoring.share = c.share;
  fit.clip_censoring.margin_sigmas = c.margin_sigmas;
  return fit;
}

}  // namespace

JointFit FitJointGlobals(const Table& table, const FacetFilmModel& model, const CieData& cie,
                         const FitSample& sample, const FitSample& coarse_sample, const JointFitOptions& o) {
  CheckJointFitOptions(o);
  JointFitRun run(table, model, cie, sample, coarse_sample, o);
  const JointFit located = run.Locate();
  const ClipCensoring censoring = CensorAtFit(table, model, cie, sample, located, o);
  if (censoring.colours == 0) return WithClipCensoring(run.Finish(), censoring, o);
  const FitSample kept = WithoutColours(sample, censoring.censored);
  return WithClipCensoring(JointFitRun(table, model, cie, kept, kept, o).FinishFrom(located), censoring, o);
}

JointFit FitJointGlobalsNear(const Table& table, const FacetFilmModel& model, const CieData& cie,
                             const FitSample& sample, const JointFit& start, const JointFitOptions& o) {
  CheckJointFitOptions(o);
  FILMCOLOR_CHECK(!o.fit_film_index && !o.fit_white_balance);
  const ClipCensoring censoring = CensorAtFit(table, model, cie, sample, start, o);
  FitSample kept;
  if (censoring.colours > 0) kept = WithoutColours(sample, censoring.censored);
  const FitSample& used = censoring.colours > 0 ? kept : sample;
  return WithClipCensoring(JointFitRun(table, model, cie, used, used, o).RunFrom(start), censoring, o);
}

Table JointFitColumn(const FacetFilmModel& model, const CieData& cie, const JointFit& fit,
                     const std::vector<double>& theta_m_deg, double min_lightness) {
  return JointFitTable(model, cie, fit, {fit.d0_nm}, theta_m_deg, min_lightness);
}

Table JointFitTable(const FacetFilmModel& model, const CieData& cie, const JointFit& fit,
                    const std::vector<double>& d0_nm, const std::vector<double>& theta_m_deg, double min_lightness) {
  TableSpec spec;
  spec.axes.d0_nm = d0_nm;
  spec.axes.theta_m_deg = theta_m_deg;
  spec.axes.roughness = {fit.roughness};
  spec.min_lightness = min_lightness;
  if (!fit.film_model) return GenerateTable(model, spec);
  FacetModelConfig c = model.config();
  c.film = FilmVariant(c.film, *fit.film_model, fit.film_parameter, c.ambient_index);
  return GenerateTable(FacetFilmModel(c, cie), spec);
}

}  // namespace filmcolor
