#include "invert/invert_files.h"

#include <algorithm>
#include <chrono>
#include <iterator>
#include <optional>
#include <stdexcept>

#include "common/core/errors.h"
#include "common/io/cie_files.h"
#include "common/io/table_io.h"
#include "common/io/truth_io.h"

namespace filmcolor {
namespace {

// Reads the image, height map and truth ("read_image", "read_truth"), then
// runs Invert on `table` and `cie`.
InversionResult InvertImageFiles(const InversionFiles& files, const TableSource& table, const CieData* cie_loaded,
                                 const InversionOptions& options, const StageObserver& on_stage,
                                 SearchIndexCache* search_indices) {
  using Clock = std::chrono::steady_clock;
  std::vector<std::pair<std::string, double>> reading;  // the reading stages, before Invert's
  auto t0 = Clock::now();
  const auto done = [&](const std::string& stage) {
    const auto now = Clock::now();
    reading.emplace_back(stage, std::chrono::duration<double>(now - t0).count());
    if (on_stage) on_stage(stage, reading.back().second);
    t0 = now;
  };
  const ImageFiles images = ReadImageFiles(files);
  std::optional<CieData> cie_read;
  if (!cie_loaded) cie_read = LoadCieData();
  const CieData& cie = cie_loaded ? *cie_loaded : *cie_read;
  done("read_image");
  std::optional<SceneTruth> truth;
  if (!files.truth.empty()) {
    try {
      truth = ReadSceneTruthHdf5(files.truth, files.limits);
    } catch (const InputError& e) {
      throw QuantityError(inversion_quantity::kTruth, e.what());
    }
    const RgbImage& image = images.image;
    if (truth->width != image.width || truth->height != image.height)
      throw QuantityError(inversion_quantity::kTruth, files.truth + ": the truth is " + std::to_string(truth->width) +
                                                          " x " + std::to_string(truth->height) + ", the image " +
                                                          files.image + " " + std::to_string(image.width) + " x " +
                                                          std::to_string(image.height) + "; expected the same size");
    done("read_truth");
  }
  InversionInputs inputs{images.image, table, cie, images.heights ? &*images.heights : nullptr,
                         truth ? &*truth : nullptr};
  inputs.search_indices = search_indices;
  InversionResult r = Invert(inputs, options, on_stage);
  r.timings_s.insert(r.timings_s.begin(), reading.begin(), reading.end());
  return r;
}

// Hdf5TableFile's check of a selected index range, and its message.
std::pair<std::size_t, std::size_t> SelectedRange(const std::string& path,
                                                  const std::optional<std::pair<std::size_t, std::size_t>>& range,
                                                  std::size_t size, const std::string& axis_name) {
  if (!range) return {0, size};
  const auto [first, last] = *range;
  if (!(first < last && last <= size))
    throw InputError(path + ": " + axis_name + " index range [" + std::to_string(first) + ", " + std::to_string(last) +
                     ") is empty or beyond the table's " + std::to_string(size) + " " + axis_name + " values");
  return {first, last};
}

}  // namespace

ImageFiles ReadImageFiles(const InversionFiles& files) {
  ImageFiles f;
  f.image = LoadRgbImage(files.image, files.limits);
  if (!files.height.empty()) f.heights = LoadHeightMap(files.height, files.height_options, files.limits);
  return f;
}

InversionResult InvertFiles(const InversionFiles& files, const InversionOptions& options,
                            const StageObserver& on_stage) {
  const Hdf5TableFile table(files.table, files.limits);
  return InvertImageFiles(files, table, nullptr, options, on_stage, nullptr);
}

InversionResult InvertFiles(const InversionFiles& files, const TableSource& table, const CieData& cie,
                            const InversionOptions& options, const StageObserver& on_stage,
                            SearchIndexCache* search_indices) {
  return InvertImageFiles(files, table, &cie, options, on_stage, search_indices);
}

LoadedTable::LoadedTable(std::string path, const TableSelection& load, const ReadLimits& limits)
    : path_(std::move(path)),
      table_(!load.d0_range && !load.alpha_range
                 ? ReadTableHdf5(path_, load, limits)
                 : throw std::logic_error("LoadedTable: loads whole axes (a sub-range is chosen per Read)")),
      has_xyz_(load.read_xyz),
      has_reflectance_(load.read_reflectance) {}

// The sub-table of the selected D0 and α ranges: node arrays
// [nD0][nθ][nα](×3) restricted to [d0_first, d0_last) × all θm ×
// [alpha_first, alpha_last), the reflectance [nD0][nθ][nλ] to the D0 range.
Table LoadedTable::Read(const TableSelection& sel) const {
  if (sel.read_xyz && !has_xyz_) throw std::logic_error("LoadedTable " + path_ + ": XYZ asked for but not loaded");
  if (sel.read_reflectance && !has_reflectance_)
    throw std::logic_error("LoadedTable " + path_ + ": reflectance asked for but not loaded");
  const TableAxes& ax = table_.axes;
  // Plain variables, not structured bindings: the lambdas below capture them,
  // which C++17 (and clang 14, the sanitizer build's compiler) does not allow
  // for bindings.
  const std::pair<std::size_t, std::size_t> d0_range = SelectedRange(path_, sel.d0_range, ax.nD0(), "D0");
  const std::pair<std::size_t, std::size_t> alpha_range =
      SelectedRange(path_, sel.alpha_range, ax.nAlpha(), "alpha");
  const std::size_t d0_first = d0_range.first, d0_last = d0_range.second;
  const std::size_t alpha_first = alpha_range.first, alpha_last = alpha_range.second;
  if (d0_first == 0 && d0_last == ax.nD0() && alpha_first == 0 && alpha_last == ax.nAlpha()) {
    Table t = table_;
    if (!sel.read_xyz) t.xyz.clear();
    if (!sel.read_reflectance) t.reflectance.clear();
    return t;
  }
  Table t;
  t.grid = table_.grid;
  t.film = table_.film;
  t.substrate = table_.substrate;
  t.text_attrs = table_.text_attrs;
  t.number_attrs = table_.number_attrs;
  t.facet_length_nm = table_.facet_length_nm;
  t.ambient_index = table_.ambient_index;
  t.cutoff_deg = table_.cutoff_deg;
  std::copy(std::begin(table_.white_xyz), std::end(table_.white_xyz), t.white_xyz);
  const auto sub = [](const std::vector<double>& v, std::size_t first, std::size_t last) {
    return std::vector<double>(v.begin() + static_cast<std::ptrdiff_t>(first),
                               v.begin() + static_cast<std::ptrdiff_t>(last));
  };
  t.axes.d0_nm = sub(ax.d0_nm, d0_first, d0_last);
  t.axes.theta_m_deg = ax.theta_m_deg;
  t.axes.roughness = sub(ax.roughness, alpha_first, alpha_last);
  const std::size_t n_theta = ax.nTheta(), n_alpha = ax.nAlpha(), sel_alpha = alpha_last - alpha_first;
  // Copies runs of `sel_alpha · width` values, one per (D0, θm) of the selection.
  const auto cut = [&](const auto& from, auto& to, std::size_t width) {
    if (from.empty()) return;
    to.reserve((d0_last - d0_first) * n_theta * sel_alpha * width);
    for (std::size_t id = d0_first; id < d0_last; ++id)
      for (std::size_t it = 0; it < n_theta; ++it) {
        const std::size_t start = ((id * n_theta + it) * n_alpha + alpha_first) * width;
        to.insert(to.end(), from.begin() + static_cast<std::ptrdiff_t>(start),
                  from.begin() + static_cast<std::ptrdiff_t>(start + sel_alpha * width));
      }
  };
  cut(table_.lab, t.lab, 3);
  if (sel.read_xyz) cut(table_.xyz, t.xyz, 3);
  cut(table_.valid, t.valid, 1);
  cut(table_.flags, t.flags, 1);
  if (sel.read_reflectance && !table_.reflectance.empty()) {
    const std::size_t per_d0 = n_theta * table_.grid.size();
    t.reflectance.assign(table_.reflectance.begin() + static_cast<std::ptrdiff_t>(d0_first * per_d0),
                         table_.reflectance.begin() + static_cast<std::ptrdiff_t>(d0_last * per_d0));
  }
  return t;
}

}  // namespace filmcolor
