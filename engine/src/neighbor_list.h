// Cell list and Verlet pair list for disks in a box periodic in x and/or y.
//
// A rebuild sorts the particles by cell (the returned permutation, so that neighbours sit
// close in memory) and lists every pair closer than r_i + r_j + skin once, with the periodic
// image of j that is nearest to i. Cost linear in N. Small or narrow boxes (fewer than 3 cells
// along a periodic direction) fall back to an all-pairs search with minimum images.
#pragma once

#include <cstdint>
#include <span>
#include <vector>

namespace dem {

struct PairList {
  std::vector<std::uint32_t> i, j;   // slots, i != j
  std::vector<std::int8_t> image_x;  // r_ij = r_i - r_j + image * L
  std::vector<std::int8_t> image_y;
  std::vector<double> delta_t;  // tangential spring (contact history), 0 if none

  std::size_t size() const { return i.size(); }
  void clear() {
    i.clear();
    j.clear();
    image_x.clear();
    image_y.clear();
    delta_t.clear();
  }
};

struct BoxGeometry {
  double lx = 0, ly = 0;
  bool periodic_x = false, periodic_y = false;
};

class NeighborBuilder {
 public:
  // Cell order of the particles: order[k] is the slot that goes to position k.
  void SortOrder(std::span<const double> x, std::span<const double> y, double max_radius,
                 double skin, const BoxGeometry& box, std::vector<std::uint32_t>* order);

  // Lists the pairs of particles (already in cell order) within r_i + r_j + skin.
  void Build(std::span<const double> x, std::span<const double> y, std::span<const double> radius,
             double skin, const BoxGeometry& box, PairList* out);

 private:
  void SetupGrid(std::span<const double> x, std::span<const double> y, double cell,
                 const BoxGeometry& box);
  int CellOf(double x, double y) const;
  void BuildAllPairs(std::span<const double> x, std::span<const double> y,
                     std::span<const double> radius, double skin, const BoxGeometry& box,
                     PairList* out);

  int nx_ = 1, ny_ = 1;
  double x0_ = 0, y0_ = 0, cw_ = 1, ch_ = 1;
  bool use_cells_ = false;
  std::vector<std::uint32_t> cell_start_, cell_of_, sorted_;
};

}  // namespace dem
