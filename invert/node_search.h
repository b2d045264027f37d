// Nearest table node by CIEDE2000 (docs/model.md §4).
//
// Candidates come from a FLANN kd-tree over the nodes' CIELAB points
// (`flann::KDTreeSingleIndexParams`, exact): the k nearest by Euclidean ΔE*ab,
// re-ranked by CIEDE2000.  This is an approximation of the exact CIEDE2000
// minimum (the two metrics rank differently), which `ExhaustiveNearest`
// computes over every point and against which the kd-tree path is measured.
//
// Identical Lab points (θm = 0 has one colour for every α) are merged into
// one search point; the representative node is the lowest node index of the
// group, and `group_of` keeps every member.
// Ties in ΔE00 go to the lower node index.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "common/colour/colour.h"

namespace filmcolor {

struct NodeMatch {
  static constexpr std::uint32_t kNone = 0xffffffffu;
  std::uint32_t node = kNone;  // table node index (Table::NodeIndex)
  double delta_e00 = 0;        // CIEDE2000 to the query
  double delta_e76_sq = 0;     // squared ΔE*ab to the query
};

struct SearchOptions {
  int knn = 8;            // kd-tree candidates re-ranked by CIEDE2000 (≥ 1)
  bool exhaustive = false;  // exact CIEDE2000 minimum over all points instead
  int cores = 0;          // FLANN / OpenMP threads for batch queries (0 = all)
};

class NodeSearch {
 public:
  // `lab` [n][3] float (the table's /lab layout), `nodes[i]` the table node of
  // point i (ascending).  An empty point set is allowed: every query then
  // returns NodeMatch{} (node = kNone).
  NodeSearch(const std::vector<float>& lab, const std::vector<std::uint32_t>& nodes, SearchOptions options);
  ~NodeSearch();
  NodeSearch(const NodeSearch&) = delete;
  NodeSearch& operator=(const NodeSearch&) = delete;

  std::size_t point_count() const;   // after merging duplicates
  std::size_t node_count() const;    // before merging
  double build_seconds() const;

  NodeMatch Nearest(const Vec3& lab) const;
  // The k nearest search points by ΔE*ab (each as its representative node),
  // sorted by CIEDE2000 then node: the material for checks beyond the best
  // answer (e.g. another interference order).  Empty for a non-finite query.
  // `points`, if given, receives each candidate's search point (for Members).
  std::vector<NodeMatch> Candidates(const Vec3& lab, std::size_t k, std::vector<std::uint32_t>* points = nullptr) const;
  // Every node merged into search point `point` (identical Lab), ascending;
  // the first is the representative.
  std::pair<const std::uint32_t*, const std::uint32_t*> Members(std::uint32_t point) const;
  // Batch form, parallel over queries.
  std::vector<NodeMatch> Nearest(const std::vector<Vec3>& labs) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The reference: exact CIEDE2000 minimum over all points (ties → lower node).
NodeMatch ExhaustiveNearest(const std::vector<float>& lab, const std::vector<std::uint32_t>& nodes, const Vec3& query);

}  // namespace filmcolor
