// Grain-model inversion (invert/grain.h): grains as the connected components
// of equal-enough neighbouring thickness estimates, and their histogram.
#include "invert/grain.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>

#include "common/core/raster.h"
#include "common/core/errors.h"

namespace filmcolor {
namespace {

// Disjoint-set forest over pixel indices: path compression in Find, union by
// size in Unite (Tarjan 1975, docs/REFERENCES.md).  Indices fit in 32 bits
// (GroupGrains refuses larger maps).
class UnionFind {
 public:
  explicit UnionFind(std::size_t n) : parent_(n), size_(n, 1) {
    for (std::size_t i = 0; i < n; ++i) parent_[i] = static_cast<std::uint32_t>(i);
  }

  std::uint32_t Find(std::uint32_t i) {
    std::uint32_t root = i;
    while (parent_[root] != root) root = parent_[root];
    while (parent_[i] != root) {  // second pass: point the whole path at the root
      const std::uint32_t next = parent_[i];
      parent_[i] = root;
      i = next;
    }
    return root;
  }

  void Unite(std::uint32_t a, std::uint32_t b) {
    a = Find(a);
    b = Find(b);
    if (a == b) return;
    if (size_[a] < size_[b]) std::swap(a, b);
    parent_[b] = a;
    size_[a] += size_[b];
  }

  std::uint32_t Size(std::uint32_t root) const { return size_[root]; }

 private:
  std::vector<std::uint32_t> parent_;
  std::vector<std::uint32_t> size_;
};

}  // namespace

// ---------------------------------------------------------------------------
// Grouping (the rule in grain.h).  One raster pass joins each taking-part
// pixel to its already-visited neighbours (left, up, and with 8-connectivity
// up-left and up-right), which covers every neighbour pair once.  A second
// raster pass meets each component first at its first pixel in raster order
// and gives it the next id, or −1 when it has fewer than min_pixels pixels.
GrainMap GroupGrains(int width, int height, const std::vector<float>& thickness_nm,
                     const GrainGroupingOptions& options) {
  if (width < 1 || height < 1) {
    std::ostringstream os;
    os << "grain grouping: the image is " << width << " x " << height << ", expected width and height >= 1";
    throw InputError(os.str());
  }
  const std::size_t n = PixelCount(width, height);
  if (thickness_nm.size() != n) {
    std::ostringstream os;
    os << "grain grouping: the thickness map has " << thickness_nm.size() << " values but the image is " << width
       << " x " << height << " (expected " << n << ")";
    throw InputError(os.str());
  }
  constexpr std::size_t kMaxPixels = static_cast<std::size_t>(std::numeric_limits<std::int32_t>::max());
  if (n > kMaxPixels) {
    std::ostringstream os;
    os << "grain grouping: the image is " << width << " x " << height << " = " << n << " pixels, expected at most "
       << kMaxPixels;
    throw InputError(os.str());
  }
  if (!std::isfinite(options.tolerance_nm) || !(options.tolerance_nm >= 0)) {
    std::ostringstream os;
    os << "grain grouping: tolerance_nm is " << options.tolerance_nm << ", expected a finite value >= 0";
    throw InputError(os.str());
  }
  if (options.min_pixels < 1) {
    std::ostringstream os;
    os << "grain grouping: min_pixels is " << options.min_pixels << ", expected >= 1";
    throw InputError(os.str());
  }

  const double tol = options.tolerance_nm;
  const auto joined = [&](std::size_t i, std::size_t j) {
    // Both finite (checked by the caller for i, here for j); the difference in double.
    return std::isfinite(thickness_nm[j]) &&
           std::abs(static_cast<double>(thickness_nm[i]) - static_cast<double>(thickness_nm[j])) <= tol;
  };

  UnionFind sets(n);
  const std::size_t w = static_cast<std::size_t>(width);
  for (int y = 0; y < height; ++y) {
    const std::size_t row = static_cast<std::size_t>(y) * w;
    for (int x = 0; x < width; ++x) {
      const std::size_t i = row + static_cast<std::size_t>(x);
      if (!std::isfinite(thickness_nm[i])) continue;
      const auto id = static_cast<std::uint32_t>(i);
      if (x > 0 && joined(i, i - 1)) sets.Unite(id, static_cast<std::uint32_t>(i - 1));
      if (y == 0) continue;
      const std::size_t up = i - w;
      if (joined(i, up)) sets.Unite(id, static_cast<std::uint32_t>(up));
      if (!options.eight_connected) continue;
      if (x > 0 && joined(i, up - 1)) sets.Unite(id, static_cast<std::uint32_t>(up - 1));
      if (x + 1 < width && joined(i, up + 1)) sets.Unite(id, static_cast<std::uint32_t>(up + 1));
    }
  }

  GrainMap out;
  out.width = width;
  out.height = height;
  out.grain_id.assign(n, -1);
  constexpr std::int32_t kUnseen = -2;
  std::vector<std::int32_t> root_id(n, kUnseen);  // per root: its grain id, −1 (too small) or unseen
  const auto min_pixels = static_cast<std::uint32_t>(options.min_pixels);
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(thickness_nm[i])) continue;
    const std::uint32_t root = sets.Find(static_cast<std::uint32_t>(i));
    if (root_id[root] == kUnseen) {
      if (sets.Size(root) >= min_pixels) {
        root_id[root] = static_cast<std::int32_t>(out.pixel_count.size());
        out.pixel_count.push_back(sets.Size(root));
      } else {
        root_id[root] = -1;
      }
    }
    out.grain_id[i] = root_id[root];
  }
  return out;
}

// ---------------------------------------------------------------------------
// Grain thickness histogram.  Bin k is [e0 + k·b, e0 + (k+1)·b) with
// e0 = floor(min / b)·b, k = 0 … floor((max − e0) / b).  The quotient
// (D − e0) / b can round across an edge, so a value is moved to the bin whose
// stored left edges e0 + k·b enclose it.  Bin widths needing more than 10^7
// bins are refused rather than allocated.
GrainHistogram MakeGrainHistogram(const std::vector<double>& grain_thickness_nm, double bin_nm) {
  if (!std::isfinite(bin_nm) || !(bin_nm > 0)) {
    std::ostringstream os;
    os << "grain histogram: bin_nm is " << bin_nm << ", expected a finite value > 0";
    throw InputError(os.str());
  }
  GrainHistogram hist;
  hist.bin_nm = bin_nm;

  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (std::size_t g = 0; g < grain_thickness_nm.size(); ++g) {
    const double d = grain_thickness_nm[g];
    if (std::isnan(d)) continue;
    if (std::isinf(d)) {
      std::ostringstream os;
      os << "grain histogram: grain " << g << " has thickness " << d << " nm, expected a finite value or NaN";
      throw InputError(os.str());
    }
    lo = std::min(lo, d);
    hi = std::max(hi, d);
  }
  if (lo > hi) return hist;  // no finite thickness

  hist.first_edge_nm = std::floor(lo / bin_nm) * bin_nm;
  constexpr double kMaxBins = 1e7;
  const double last_bin = std::max(0.0, std::floor((hi - hist.first_edge_nm) / bin_nm));
  if (!(last_bin + 1 <= kMaxBins)) {
    std::ostringstream os;
    os << "grain histogram: bin_nm " << bin_nm << " would need " << last_bin + 1 << " bins for thicknesses " << lo
       << " to " << hi << " nm, expected at most " << kMaxBins;
    throw InputError(os.str());
  }
  const std::size_t bins = static_cast<std::size_t>(last_bin) + 1;
  hist.count.assign(bins, 0);
  const auto edge = [&](std::size_t k) { return hist.first_edge_nm + static_cast<double>(k) * bin_nm; };

  for (const double d : grain_thickness_nm) {
    if (std::isnan(d)) continue;
    const double q = std::floor((d - hist.first_edge_nm) / bin_nm);
    std::size_t k = q <= 0 ? 0 : std::min(static_cast<std::size_t>(q), bins - 1);
    if (k + 1 < bins && d >= edge(k + 1)) ++k;
    if (k > 0 && d < edge(k)) --k;
    ++hist.count[k];
  }
  return hist;
}

}  // namespace filmcolor
