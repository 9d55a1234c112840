#include "neighbor_list.h"

#include <algorithm>
#include <cmath>

namespace dem {
namespace {

constexpr std::size_t kAllPairsMax = 48;

std::int8_t NearestImage(double d, double length, bool periodic) {
  if (!periodic) return 0;
  if (d > 0.5 * length) return -1;
  if (d < -0.5 * length) return 1;
  return 0;
}

void AxisGrid(std::span<const double> v, double cell, double length, bool periodic, int* n,
              double* origin, double* width) {
  if (periodic) {
    *origin = 0;
    *n = std::max(1, static_cast<int>(std::floor(length / cell)));
    *width = length / *n;
    return;
  }
  double lo = v.empty() ? 0 : v[0], hi = lo;
  for (double a : v) {
    lo = std::min(lo, a);
    hi = std::max(hi, a);
  }
  *origin = lo;
  *n = std::max(1, static_cast<int>(std::floor((hi - lo) / cell)) + 1);
  *width = cell;
}

// Lists (a, b) if they are within r_a + r_b + skin, with the image of b nearest to a.
void TryPair(std::uint32_t a, std::uint32_t b, std::span<const double> x, std::span<const double> y,
             std::span<const double> radius, double skin, const BoxGeometry& box, PairList* out) {
  double dx = x[a] - x[b], dy = y[a] - y[b];
  const std::int8_t ix = NearestImage(dx, box.lx, box.periodic_x);
  const std::int8_t iy = NearestImage(dy, box.ly, box.periodic_y);
  dx += ix * box.lx;
  dy += iy * box.ly;
  const double cut = radius[a] + radius[b] + skin;
  if (dx * dx + dy * dy >= cut * cut) return;
  out->i.push_back(a);
  out->j.push_back(b);
  out->image_x.push_back(ix);
  out->image_y.push_back(iy);
}

}  // namespace

void NeighborBuilder::SetupGrid(std::span<const double> x, std::span<const double> y, double cell,
                                const BoxGeometry& box) {
  AxisGrid(x, cell, box.lx, box.periodic_x, &nx_, &x0_, &cw_);
  AxisGrid(y, cell, box.ly, box.periodic_y, &ny_, &y0_, &ch_);
  use_cells_ =
      x.size() > kAllPairsMax && (!box.periodic_x || nx_ >= 3) && (!box.periodic_y || ny_ >= 3);
  if (!use_cells_) return;
  const std::size_t ncell = static_cast<std::size_t>(nx_) * ny_;
  cell_start_.assign(ncell + 1, 0);
  cell_of_.resize(x.size());
  for (std::size_t k = 0; k < x.size(); ++k) {
    const int c = CellOf(x[k], y[k]);
    cell_of_[k] = static_cast<std::uint32_t>(c);
    ++cell_start_[c + 1];
  }
  for (std::size_t c = 0; c < ncell; ++c) cell_start_[c + 1] += cell_start_[c];
}

int NeighborBuilder::CellOf(double x, double y) const {
  const int cx = std::clamp(static_cast<int>(std::floor((x - x0_) / cw_)), 0, nx_ - 1);
  const int cy = std::clamp(static_cast<int>(std::floor((y - y0_) / ch_)), 0, ny_ - 1);
  return cy * nx_ + cx;
}

void NeighborBuilder::SortOrder(std::span<const double> x, std::span<const double> y,
                                double max_radius, double skin, const BoxGeometry& box,
                                std::vector<std::uint32_t>* order) {
  order->resize(x.size());
  SetupGrid(x, y, 2 * max_radius + skin, box);
  if (!use_cells_) {
    for (std::size_t k = 0; k < x.size(); ++k) (*order)[k] = static_cast<std::uint32_t>(k);
    return;
  }
  std::vector<std::uint32_t> next(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t k = 0; k < x.size(); ++k)
    (*order)[next[cell_of_[k]]++] = static_cast<std::uint32_t>(k);
}

void NeighborBuilder::BuildAllPairs(std::span<const double> x, std::span<const double> y,
                                    std::span<const double> radius, double skin,
                                    const BoxGeometry& box, PairList* out) {
  const std::size_t n = x.size();
  for (std::size_t a = 0; a < n; ++a) {
    for (std::size_t b = a + 1; b < n; ++b) {
      TryPair(static_cast<std::uint32_t>(a), static_cast<std::uint32_t>(b), x, y, radius, skin, box,
              out);
    }
  }
}

void NeighborBuilder::Build(std::span<const double> x, std::span<const double> y,
                            std::span<const double> radius, double skin, const BoxGeometry& box,
                            PairList* out) {
  out->clear();
  double max_radius = 0;
  for (double r : radius) max_radius = std::max(max_radius, r);
  SetupGrid(x, y, 2 * max_radius + skin, box);
  if (!use_cells_) {
    BuildAllPairs(x, y, radius, skin, box, out);
  } else {
    // Particles are in cell order; the counting sort of SetupGrid sees them already grouped,
    // but cell_start_ is recomputed here from their current cells.
    sorted_.resize(x.size());
    std::vector<std::uint32_t> next(cell_start_.begin(), cell_start_.end() - 1);
    for (std::size_t k = 0; k < x.size(); ++k)
      sorted_[next[cell_of_[k]]++] = static_cast<std::uint32_t>(k);
    static constexpr int kStencil[4][2] = {{1, 0}, {-1, 1}, {0, 1}, {1, 1}};
    for (int cy = 0; cy < ny_; ++cy) {
      for (int cx = 0; cx < nx_; ++cx) {
        const int c = cy * nx_ + cx;
        for (std::uint32_t ka = cell_start_[c]; ka < cell_start_[c + 1]; ++ka) {
          const std::uint32_t a = sorted_[ka];
          auto try_pair = [&](std::uint32_t b) { TryPair(a, b, x, y, radius, skin, box, out); };
          for (std::uint32_t kb = ka + 1; kb < cell_start_[c + 1]; ++kb) try_pair(sorted_[kb]);
          for (const auto& s : kStencil) {
            int ncx = cx + s[0], ncy = cy + s[1];
            if (box.periodic_x) ncx = (ncx + nx_) % nx_;
            if (box.periodic_y) ncy = (ncy + ny_) % ny_;
            if (ncx < 0 || ncx >= nx_ || ncy < 0 || ncy >= ny_) continue;
            const int nc = ncy * nx_ + ncx;
            for (std::uint32_t kb = cell_start_[nc]; kb < cell_start_[nc + 1]; ++kb) {
              try_pair(sorted_[kb]);
            }
          }
        }
      }
    }
  }
  out->delta_t.assign(out->i.size(), 0.0);
}

}  // namespace dem
