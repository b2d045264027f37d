#include "invert/invert_files.h"

#include <chrono>
#include <optional>

#include "common/core/errors.h"
#include "common/io/cie_files.h"
#include "common/io/table_io.h"
#include "common/io/truth_io.h"

namespace filmcolor {

InversionResult InvertFiles(const InversionFiles& files, const InversionOptions& options,
                            const StageObserver& on_stage) {
  using Clock = std::chrono::steady_clock;
  std::vector<std::pair<std::string, double>> reading;  // the reading stages, before Invert's
  auto t0 = Clock::now();
  const auto done = [&](const std::string& stage) {
    const auto now = Clock::now();
    reading.emplace_back(stage, std::chrono::duration<double>(now - t0).count());
    if (on_stage) on_stage(stage, reading.back().second);
    t0 = now;
  };
  const RgbImage image = LoadRgbImage(files.image);
  std::optional<HeightMap> heights;
  if (!files.height.empty()) heights = LoadHeightMap(files.height, files.height_options);
  const CieData cie = LoadCieData();
  done("read_image");
  std::optional<SceneTruth> truth;
  if (!files.truth.empty()) {
    try {
      truth = ReadSceneTruthHdf5(files.truth);
    } catch (const InputError& e) {
      throw QuantityError(inversion_quantity::kTruth, e.what());
    }
    if (truth->width != image.width || truth->height != image.height)
      throw QuantityError(inversion_quantity::kTruth, files.truth + ": the truth is " + std::to_string(truth->width) +
                                                          " x " + std::to_string(truth->height) + ", the image " +
                                                          files.image + " " + std::to_string(image.width) + " x " +
                                                          std::to_string(image.height) + "; expected the same size");
    done("read_truth");
  }
  const Hdf5TableFile table(files.table);
  const InversionInputs inputs{image, table, cie, heights ? &*heights : nullptr, truth ? &*truth : nullptr};
  InversionResult r = Invert(inputs, options, on_stage);
  r.timings_s.insert(r.timings_s.begin(), reading.begin(), reading.end());
  return r;
}

}  // namespace filmcolor
